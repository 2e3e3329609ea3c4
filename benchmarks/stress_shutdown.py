"""Stress clean shutdown: start each node as a real process N times and signal it at a random
moment while a 1 kHz stream flows; count clean exits.

    .venv/bin/python benchmarks/stress_shutdown.py --repeats 30 [--kinds compressor recovery] \
        [--out benchmarks/results/stress_shutdown.json]
    .venv/bin/python benchmarks/stress_shutdown.py --from-start ...   (signal while still starting)

A simulator (1 kHz) and a compressor run as the stream; each repetition starts one process of
each kind under test (concurrently, unique node names), waits until it is in the graph, waits a
seeded random 0..1.2 s and sends SIGINT (even repetitions) or SIGTERM (odd). A run is clean when
the exit code is 0 and the output has no traceback / FATAL / "context is invalid". Prints per
kind: clean / total, the failures' last lines, and /proc/loadavg. Exit 0 iff every run was clean.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from tactile_common.ros.env import apply_ros_defaults

from benchlib import Recorder, add_out_argument

apply_ros_defaults()
BIN = Path(sys.executable).parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from soak import train_model  # noqa: E402

BAD = ('Traceback', 'FATAL', 'context is invalid', 'never retrieved', 'HANG:')


def start(exe, *params):
    cmd = [str(BIN / exe), '--ros-args']
    for p in params:
        cmd += ['-r', p] if p.startswith('__') else ['-p', p]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def cpu_seconds(pid: int) -> float:
    """utime + stime of a live process (s), from /proc."""
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rpartition(')')[2].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--repeats', type=int, default=30)
    ap.add_argument('--kinds', nargs='+',
                    default=['simulator', 'compressor', 'recovery', 'classifier'])
    ap.add_argument('--seed', type=int, default=0)
    add_out_argument(ap, 'stress_shutdown')
    ap.add_argument('--from-start', action='store_true',
                    help='signal at a random 0..2 s from when the process has used --cpu-start s '
                         'of CPU (imports, node construction), not after its node is in the graph')
    ap.add_argument('--cpu-start', type=float, default=0.2,
                    help='with --from-start: CPU seconds before the delay counts (0 includes the '
                         "interpreter's own start-up, ~0.1 s, before any project code runs)")
    args = ap.parse_args(argv)

    import rclpy
    model = train_model(Path(tempfile.mkdtemp()) / 'model', None, 64, 0, 5)
    params = {'simulator': ('simulator_node',
                            ('objects:=[banana]', 'poses_per_object:=4', 'rate_hz:=1000.0')),
              'compressor': ('compressor_node', ()), 'recovery': ('recovery_node', ()),
              'classifier': ('classifier_node', (f'model_path:={model}',))}
    stream = [start('simulator_node', 'objects:=[banana]', 'poses_per_object:=4',
                    'rate_hz:=1000.0'),
              start('compressor_node')]
    rclpy.init()
    node = rclpy.create_node('stress_shutdown')
    rng = np.random.default_rng(args.seed)
    results = {k: {'clean': 0, 'total': 0, 'failures': []} for k in args.kinds}
    load = [open('/proc/loadavg').read().strip()]
    t0 = time.monotonic()
    try:
        for rep in range(args.repeats):
            sig = signal.SIGINT if rep % 2 == 0 else signal.SIGTERM
            procs = {}
            for kind in args.kinds:
                exe, ps = params[kind]
                name = f'{kind}_stress_{rep}'
                delay = float(rng.uniform(0, 2.0 if args.from_start else 1.2))
                procs[f'/{name}'] = (kind, start(exe, *ps, f'__node:={name}'), delay)
            seen, deadline = {}, time.monotonic() + 90
            while procs and time.monotonic() < deadline:
                names = {f'{ns.rstrip("/")}/{n}' for n, ns in node.get_node_names_and_namespaces()}
                now = time.monotonic()
                for name in list(procs):
                    kind, p, delay = procs[name]
                    if args.from_start:
                        if p.poll() is None and cpu_seconds(p.pid) >= args.cpu_start:
                            seen.setdefault(name, now)
                    elif name in names:
                        seen.setdefault(name, now)
                    if p.poll() is not None or (name in seen and now - seen[name] >= delay):
                        if p.poll() is None:
                            p.send_signal(sig)
                        try:
                            out, err = p.communicate(timeout=60)
                        except subprocess.TimeoutExpired:   # a hang: count it, go on
                            p.kill()
                            out, err = p.communicate()
                            err += '\nHANG: still running 60 s after the signal'
                        r = results[kind]
                        r['total'] += 1
                        if p.returncode == 0 and not any(b in out + err for b in BAD):
                            r['clean'] += 1
                        else:
                            r['failures'].append({'rep': rep, 'signal': sig.name,
                                                  'rc': p.returncode, 'tail': (out + err)[-600:]})
                        del procs[name]
                time.sleep(0.02)
            for kind, p, _ in procs.values():
                p.kill()
                p.wait()
                results[kind]['total'] += 1
                results[kind]['failures'].append({'rep': rep, 'signal': sig.name, 'rc': None,
                                                  'tail': 'never appeared in the graph'})
            print(f'repetition {rep + 1}/{args.repeats}: ' +
                  ', '.join(f"{k} {v['clean']}/{v['total']}" for k, v in results.items()),
                  flush=True)
    finally:
        for p in stream:
            p.send_signal(signal.SIGINT)
        for p in stream:
            p.communicate(timeout=30)
        node.destroy_node()
        rclpy.try_shutdown()
    load.append(open('/proc/loadavg').read().strip())
    summary = {'repeats': args.repeats, 'wall_s': time.monotonic() - t0, 'loadavg': load,
               'results': results}
    print(json.dumps(summary, indent=2))
    Recorder('stress_shutdown', args).save(summary)
    return 0 if all(v['clean'] == v['total'] for v in results.values()) else 1


if __name__ == '__main__':
    sys.exit(main())
