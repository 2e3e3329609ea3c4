"""Node start-up time, this checkout (A) against a baseline checkout (B), interleaved.

For each node executable: the wall time of ``<node> --help`` (imports only: run_node prints the
parameter table before rclpy starts) and the **time to ready**: from just before the process is
started until the node's first log line (``[INFO] [...] [<node>]: ...``), which every node writes
at the end of its constructor -- after its imports, rclpy.init, its parameters, publishers and
the files it loads. No DDS discovery is involved (a first-/diagnostics or matched-publisher
definition would add discovery's seconds-long jitter to both sides). The nodes load the files
they load in use, so a lazily imported schema costs what it costs in the field:

* simulator_node: the paper catalogue (``catalogue`` parameter), one object, one pose;
* classifier_node: a small compressed (sbhe m=16) model and its measurement spec;
* serial_driver_node: a 64 x 64 calibration file (the port does not exist: it retries);
* compressor_node, recovery_node: no file (the recovery node parses the spec message later).

Each of ``--runs`` rounds runs every node once per side, A then B in even rounds and B then A in
odd ones, so machine load hits both alike; medians, min and max per side, and ratio A/B.
Also timed (A only, fresh interpreter each): ``python -c 'import pydantic'`` and ``from pydantic
import BaseModel`` against ``python -c pass``, and the import of each schema module in-process,
after its loader module (so numpy & co. are already there): what a first file load adds.

    export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=<yours>
    git worktree add --detach ../base <commit before the change>
    (cd ../base && TACTILE_VENV=$PWD/.venv bash scripts/bootstrap.sh)
    nice -n 10 .venv/bin/python benchmarks/bench_startup.py --baseline ../base --runs 15 \\
        --out benchmarks/results/startup.json

Each time is also taken as CPU time (user + system of the node process, all threads, over the
same span; 10 ms ticks), which other load on the machine disturbs far less than wall time.
Timings on a shared machine are noisy; the load average before and after is stored with them.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import selectors
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchlib import Recorder, add_out_argument

ROOT = Path(__file__).resolve().parents[1]
NODES = ('simulator_node', 'compressor_node', 'recovery_node', 'classifier_node',
         'serial_driver_node')
#: (schema module, the loader module imported before it)
SCHEMAS = (
    ('tactile_sim.core.catalogue_schema', 'tactile_sim.core.catalogue'),
    ('tactile_tools.core.graph_schema', 'tactile_tools.core.graph'),
    ('tactile_cs.core.spec_schema', 'tactile_cs.core.spec'),
    ('tactile_classify.core.features_schema', 'tactile_classify.core.features'),
    ('tactile_classify.core.model_schema', 'tactile_classify.core.model_io'),
    ('tactile_driver.core.calibration_schema', 'tactile_driver.core.calibration'),
    ('tactile_sim.io.dataset_info_schema', 'tactile_sim.io.dataset_bag'),
)
READY_TIMEOUT_S = 60.0
STOP_TIMEOUT_S = 20.0
CLK_TCK = os.sysconf('SC_CLK_TCK')
#: per node: wall and CPU (user + system, all threads) seconds of --help and of start -> ready
WHATS = ('help', 'help_cpu', 'ready', 'ready_cpu')


def make_inputs(directory: Path) -> dict[str, list[str]]:
    """The files the nodes load, written with this checkout's code; ``node -> ros args``."""
    import numpy as np

    from tactile_classify.core.dagsvm import DAGSVM
    from tactile_classify.core.features import FeatureSpec
    from tactile_classify.core.model_io import save_model
    from tactile_cs.core.sbhe import make_operator
    from tactile_driver.core.calibration import Calibration, save_calibration
    from tactile_sim.core.catalogue import PAPER_CATALOGUE
    from tactile_sim.core.dataset import generate_dataset

    ds = generate_dataset(['racquetball', 'tuna_can'], resolutions=(64,),
                          perturbations=np.arange(0, 360, 30), seed=0, progress=False)
    op = make_operator('sbhe', n=4096, m=16, block_size=32, seed=0)
    model = DAGSVM(C=0.05).fit(op.apply(ds.raw[64].reshape(len(ds), -1)), ds.labels)
    npz, _ = save_model(model, FeatureSpec.compressed(op.spec), directory / 'model',
                        class_names=ds.class_names)
    cal = save_calibration(Calibration.identity(64), directory / 'calibration.json')
    return {
        'simulator_node': ['-p', f'catalogue:={PAPER_CATALOGUE}', '-p', "objects:=['racquetball']",
                           '-p', 'poses_per_object:=1', '-p', 'rate_hz:=1.0'],
        'compressor_node': [],
        'recovery_node': [],
        'classifier_node': ['-p', f'model_path:={npz}'],
        'serial_driver_node': ['-p', f'port:={directory / "no_such_port"}',
                               '-p', f'calibration_path:={cal}'],
    }


def node_env() -> dict:
    env = dict(os.environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env['PYTHONUNBUFFERED'] = '1'
    return env


def children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def cpu_seconds(pid: int) -> float:
    """utime + stime of a running process (all its threads), seconds."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def time_help(exe: Path) -> tuple[float, float]:
    """(wall, CPU) seconds of ``<node> --help``."""
    c0, t0 = children_cpu(), time.perf_counter()
    subprocess.run([str(exe), '--help'], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   check=True, env=node_env(), timeout=READY_TIMEOUT_S)
    return time.perf_counter() - t0, children_cpu() - c0


def time_ready(exe: Path, name: str, args: list[str]) -> tuple[float, float]:
    """(wall, CPU) seconds from before Popen until the node's first log line; the node is then
    stopped."""
    pattern = re.compile(rb'\] \[' + re.escape(name.encode()) + rb'\]: ')
    t0 = time.perf_counter()
    proc = subprocess.Popen([str(exe), '--ros-args', *args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, env=node_env())
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    os.set_blocking(proc.stdout.fileno(), False)
    buf, ready, cpu, output = b'', None, None, b''
    try:
        while ready is None:
            left = READY_TIMEOUT_S - (time.perf_counter() - t0)
            if left <= 0 or not sel.select(timeout=left):
                raise RuntimeError(f'{name}: no log line in {READY_TIMEOUT_S:g} s: '
                                   f'{output[-2000:]!r}')
            chunk = proc.stdout.read() or b''
            if not chunk and proc.poll() is not None:
                raise RuntimeError(f'{name} exited ({proc.returncode}): {output[-2000:]!r}')
            now = time.perf_counter()
            output += chunk
            buf += chunk
            *lines, buf = buf.split(b'\n')
            if any(pattern.search(line) for line in lines) or pattern.search(buf):
                ready, cpu = now - t0, cpu_seconds(proc.pid)
    finally:
        sel.close()
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        proc.stdout.close()
    return ready, cpu


def summary(values: list[float]) -> dict:
    ms = [1e3 * v for v in values]
    return {'median_ms': round(statistics.median(ms), 1), 'min_ms': round(min(ms), 1),
            'max_ms': round(max(ms), 1), 'n': len(ms)}


def compare(a: list[float], b: list[float]) -> dict:
    sa, sb = summary(a), summary(b)
    return {'a': sa, 'b': sb, 'ratio': round(sa['median_ms'] / sb['median_ms'], 3),
            'diff_ms': round(sa['median_ms'] - sb['median_ms'], 1)}


def python_c(python: Path, code: str) -> tuple[float, float]:
    """(wall, CPU) seconds of ``python -c code``."""
    c0, t0 = children_cpu(), time.perf_counter()
    subprocess.run([str(python), '-c', code], check=True, env=node_env(),
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0, children_cpu() - c0


def import_seconds(python: Path, module: str, after: str) -> tuple[float, float]:
    """In a fresh interpreter: (wall, CPU) seconds to import ``module`` once ``after`` is."""
    code = (f'import time, {after}\nt, c = time.perf_counter(), time.process_time()\n'
            f'import {module}\nprint(time.perf_counter() - t, time.process_time() - c)')
    out = subprocess.run([str(python), '-c', code], check=True, env=node_env(),
                         capture_output=True, text=True)
    wall, cpu = out.stdout.split()[-2:]
    return float(wall), float(cpu)


def git_commit(checkout: Path) -> str:
    head = subprocess.run(['git', '-C', str(checkout), 'rev-parse', 'HEAD'], capture_output=True,
                          text=True, check=True).stdout.strip()
    dirty = subprocess.run(['git', '-C', str(checkout), 'status', '--porcelain', '--', 'src'],
                           capture_output=True, text=True, check=True).stdout.strip()
    return head + ('+dirty' if dirty else '')


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--baseline', type=Path, required=True,
                    help='checkout B (its .venv made by scripts/bootstrap.sh)')
    ap.add_argument('--runs', type=int, default=10, help='rounds (default 10)')
    ap.add_argument('--nodes', nargs='+', default=list(NODES), choices=NODES)
    add_out_argument(ap, 'startup')
    args = ap.parse_args(argv)
    rec = Recorder('bench_startup', args)
    sides = {'a': ROOT, 'b': args.baseline.resolve()}
    venvs = {k: v / '.venv' for k, v in sides.items()}
    for k, venv in venvs.items():
        for node in args.nodes:
            if not (venv / 'bin' / node).exists():
                ap.error(f'{venv / "bin" / node} missing: run scripts/bootstrap.sh in {sides[k]}')
    result = {'baseline_commit': git_commit(sides['b']), 'runs': args.runs,
              'ready': 'process start -> first log line of the node (end of its constructor)',
              'cpu': 'user + system seconds of the node process (all threads) over the same span: '
                     'far less sensitive than wall time to other load on the machine',
              'nodes': {}, 'imports': {}}
    with tempfile.TemporaryDirectory(prefix='bench_startup_') as tmp:
        inputs = make_inputs(Path(tmp))
        times = {n: {k: {w: [] for w in WHATS} for k in sides} for n in args.nodes}
        for r in range(args.runs):
            order = ('a', 'b') if r % 2 == 0 else ('b', 'a')
            for node in args.nodes:
                for k in order:
                    exe = venvs[k] / 'bin' / node
                    t = times[node][k]
                    for what, value in zip(('help', 'help_cpu'), time_help(exe), strict=True):
                        t[what].append(value)
                    ready = time_ready(exe, node, inputs[node])
                    for what, value in zip(('ready', 'ready_cpu'), ready, strict=True):
                        t[what].append(value)
            print(f'round {r + 1}/{args.runs} done (load {os.getloadavg()[0]:.2f})', flush=True)
    for node in args.nodes:
        t = times[node]
        result['nodes'][node] = {w: compare(t['a'][w], t['b'][w]) for w in WHATS}
    py = venvs['a'] / 'bin' / 'python'
    codes = {'pass': 'pass', 'import pydantic': 'import pydantic',
             'from pydantic import BaseModel': 'from pydantic import BaseModel'}
    runs = {label: [] for label in codes}
    for _ in range(args.runs):          # interleaved, like the nodes
        for label, code in codes.items():
            runs[label].append(python_c(py, code))
    bare_wall, bare_cpu = zip(*runs.pop('pass'), strict=True)
    for label, values in runs.items():
        wall, cpu = zip(*values, strict=True)
        result['imports'][label] = {
            'wall': summary(wall), 'cpu': summary(cpu),
            'python -c pass': {'wall': summary(bare_wall), 'cpu': summary(bare_cpu)},
            'diff_ms': round(1e3 * (statistics.median(wall) - statistics.median(bare_wall)), 1),
            'diff_cpu_ms': round(1e3 * (statistics.median(cpu) - statistics.median(bare_cpu)), 1)}
    for module, after in SCHEMAS:
        wall, cpu = zip(*(import_seconds(py, module, after) for _ in range(args.runs)), strict=True)
        result['imports'][module] = {'after': after, 'wall': summary(wall), 'cpu': summary(cpu)}
    import pydantic
    result['pydantic'] = pydantic.VERSION

    print(f"\nA {rec.run['commit']} vs B {result['baseline_commit'][:12]}, {args.runs} runs, "
          f"load {rec.run['loadavg_before']} -> {[round(x, 2) for x in os.getloadavg()]}")
    print(f"{'node':20} {'what':9} {'A median':>9} {'B median':>9} {'A-B':>7} {'A/B':>6}  (ms)")
    for node, r in result['nodes'].items():
        for what in WHATS:
            c = r[what]
            print(f"{node:20} {what:9} {c['a']['median_ms']:9.1f} {c['b']['median_ms']:9.1f} "
                  f"{c['diff_ms']:7.1f} {c['ratio']:6.3f}")
    for label, r in result['imports'].items():
        if 'diff_ms' in r:
            print(f"{label:45} {r['wall']['median_ms']:7.1f} ms wall, {r['cpu']['median_ms']:7.1f} "
                  f"ms CPU: {r['diff_ms']:+.1f} ms wall, {r['diff_cpu_ms']:+.1f} ms CPU over "
                  "python -c pass")
        else:
            print(f"{label:45} {r['wall']['median_ms']:7.1f} ms wall, {r['cpu']['median_ms']:7.1f} "
                  f"ms CPU (import after {r['after']})")
    rec.save(result)
    return 0


if __name__ == '__main__':
    sys.exit(main())
