"""Wall time of one ``tactile inspect`` call against a stable graph of node processes.

Three node processes (simulator, compressor and recovery, each its own participant, the
simulator streaming at ``--rate`` Hz) run in a private namespace. Once they are all listed, each
inspect command runs ``--runs`` times as a fresh process, as a user types it, timed from Popen to
exit. Each round interleaves the stack's default discovery rule (complete once every participant
on this host is seen and the graph has been quiet for 1 s) with the baseline rule that has no
participant count (``TACTILE_PARTICIPANT_COUNT=off``: the graph unchanged for ``--settle``,
3.5 s, longer than Fast DDS's discovery stall), so both see the same machine load.

    .venv/bin/python benchmarks/bench_inspect.py --runs 7 --out benchmarks/results/inspect.json
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import Recorder, add_out_argument  # noqa: E402

BIN = Path(sys.executable).parent
NS = '/bench_inspect'
NODES = ('simulator_node', 'compressor_node', 'recovery_node')
COMMANDS = {
    'node list': ['node', 'list'],
    'list': ['list'],
    'topic info': ['topic', 'info', f'{NS}/tactile/image'],
    'node info': ['node', 'info', f'{NS}/compressor_node'],
    'param get': ['param', 'get', f'{NS}/compressor_node', 'm'],
}
RULES = {'participant count': {}, 'settle only': {'TACTILE_PARTICIPANT_COUNT': 'off'}}
READY_TIMEOUT_S = 60.0


def node_env(extra: dict | None = None) -> dict:
    env = dict(os.environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env.update(extra or {})
    return env


def start_nodes(rate_hz: float) -> list[subprocess.Popen]:
    params = {'simulator_node': [f'rate_hz:={rate_hz}'], 'compressor_node': [],
              'recovery_node': []}
    procs = []
    for name in NODES:
        cmd = [str(BIN / name), '--ros-args', '-r', f'__ns:={NS}']
        for p in params[name]:
            cmd += ['-p', p]
        procs.append(subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                      env=node_env()))
    return procs


def inspect(args: list[str], extra_env: dict | None = None) -> tuple[float, str]:
    """(wall seconds, stdout) of one ``tactile inspect ARGS`` process."""
    t0 = time.perf_counter()
    res = subprocess.run([str(BIN / 'tactile'), 'inspect', *args], capture_output=True,
                         text=True, env=node_env(extra_env), timeout=60)
    wall = time.perf_counter() - t0
    if res.returncode != 0:
        raise RuntimeError(f'tactile inspect {" ".join(args)} exited {res.returncode}: '
                           f'{res.stderr.strip()[-400:]}')
    return wall, res.stdout


def wait_listed() -> None:
    """Until ``node list`` shows all three nodes (the graph is up and stable)."""
    deadline = time.monotonic() + READY_TIMEOUT_S
    want = {f'{NS}/{n}' for n in NODES}
    while time.monotonic() < deadline:
        _, out = inspect(['node', 'list', '--nodes', str(len(NODES))])
        if want <= {line.strip() for line in out.splitlines()}:
            return
    raise RuntimeError(f'the nodes were not all listed within {READY_TIMEOUT_S:g} s')


def summary(values: list[float]) -> dict:
    return {'median_s': statistics.median(values), 'min_s': min(values), 'max_s': max(values),
            'runs': len(values), 'values_s': [round(v, 4) for v in values]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--runs', type=int, default=7, help='rounds (default 7)')
    ap.add_argument('--rate', type=float, default=100.0, help='simulator rate, Hz (default 100)')
    ap.add_argument('--commands', nargs='+', default=list(COMMANDS), choices=list(COMMANDS))
    add_out_argument(ap, 'inspect')
    args = ap.parse_args(argv)
    if 'ROS_DOMAIN_ID' not in os.environ:
        ap.error('set a private ROS_DOMAIN_ID (and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST)')
    rec = Recorder('bench_inspect', args)
    times = {rule: {c: [] for c in args.commands} for rule in RULES}
    procs = start_nodes(args.rate)
    try:
        wait_listed()
        for r in range(args.runs):
            for command in args.commands:
                for rule, env in RULES.items():
                    wall, _ = inspect(COMMANDS[command], env)
                    times[rule][command].append(wall)
            print(f'round {r + 1}/{args.runs}: ' + ', '.join(
                f'{c} {times["participant count"][c][-1]:.2f} s' for c in args.commands),
                file=sys.stderr)
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
    numbers = {rule: {c: summary(v) for c, v in per.items()} for rule, per in times.items()}
    numbers['ratio_median_settle_over_count'] = {
        c: numbers['settle only'][c]['median_s'] / numbers['participant count'][c]['median_s']
        for c in args.commands}
    rec.save(numbers)
    print(f'{"command":<12} {"count rule":>11} {"settle only":>12}  ratio')
    for c in args.commands:
        a, b = numbers['participant count'][c], numbers['settle only'][c]
        print(f'{c:<12} {a["median_s"]:>9.2f} s {b["median_s"]:>10.2f} s  '
              f'{numbers["ratio_median_settle_over_count"][c]:.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
