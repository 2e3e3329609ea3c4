"""k skins at once: k full chains (simulator -> compressor -> classifier), 64 x 64, each at 1 kHz.

Each skin is one namespace (/skin0, /skin1, ...) of a graph started through the graph runner
(``tactile_tools.run_graph``), composed in this process on one EventsExecutor
(``inprocess``) or as one process per node (``processes``). One LabelMonitor per skin (in this
process) matches labels to the simulator's truth by stamp. Printed per run: sustained frame rate
per skin, drops (frames whose truth arrived without a label, plus frame slots the simulator had
to skip), p50/p99 latency from the frame's acquisition stamp to its label, CPU % per process over
the streaming window (100 % = one core), and bytes/s on the raw-image topics vs the measurement
topics (sustained rate x the CDR size of one message, measured with rclpy.serialization).

    .venv/bin/python benchmarks/bench_skins.py                       # k = 1 2 4, both modes, 60 s
    .venv/bin/python benchmarks/bench_skins.py --skins 4 --modes processes --seconds 20 \
        --out benchmarks/results/skins.json

The machine load (/proc/loadavg) is printed and stored with each run; the JSON also holds the
commit, the date, the CPU model and, per mode, the most skins that met the goal (0 unlabelled
frames, p99 latency < 20 ms).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

from tactile_common.ros.env import apply_ros_defaults

sys.path.insert(0, str(Path(__file__).resolve().parent))     # benchlib
apply_ros_defaults()

from tactile_bringup import demo  # noqa: E402  (after the ROS defaults)

CLK_TCK = os.sysconf('SC_CLK_TCK')


def cpu_seconds(pid: int | str = 'self') -> float:
    """utime + stime of a process (its threads included), seconds."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def loadavg() -> str:
    return Path('/proc/loadavg').read_text().strip()


def skin_graph(k: int, setup, rate: float, frames: int):
    """k copies of the demo chain in /skin0 .. /skin{k-1}, each streaming ``frames`` frames."""
    from dataclasses import replace

    from tactile_tools.core.graph import Graph, find_graph, load_graph
    base = load_graph(find_graph('demo'))
    nodes = []
    for i in range(k):
        for n in base.nodes:
            params = dict(n.parameters)
            if n.executable == 'simulator_node':
                params.update(rate_hz=float(rate), seed=1 + i,
                              perturbations=setup.test_perturbations,
                              max_frames=frames, wait_for_subscribers=1)
            elif n.executable == 'compressor_node':
                params.update(m=setup.m, seed=setup.phi_seed)
            elif n.executable == 'classifier_node':
                params.update(model_path=str(setup.model_path))
            nodes.append(replace(n, namespace=f'/skin{i}', parameters=params))
    return Graph(nodes=tuple(nodes), source=f'{k} skins')


def message_sizes(m: int) -> dict[str, int]:
    """CDR size (bytes) of one 64 x 64 image and one 1 x m measurement message."""
    import numpy as np
    from rclpy.serialization import serialize_message

    from tactile_common.ros.conversions import array_to_image, ns_to_stamp
    stamp = ns_to_stamp(time.time_ns())
    image = array_to_image(np.zeros((64, 64), np.float32), stamp, 'skin0/tactile_skin')
    meas = array_to_image(np.zeros((1, m), np.float32), stamp, 'sbhe-0123456789abcdef')
    return {'image': len(serialize_message(image)), 'measurements': len(serialize_message(meas))}


def run(k: int, mode: str, setup, rate: float, seconds: float, log) -> dict:
    import rclpy

    from tactile_classify.nodes.label_monitor import LabelMonitor
    from tactile_common.ros.middleware.rclpy_events import (
        make_executor,
        release_executor,
        spin_period,
    )
    from tactile_tools.run_graph import ComposedGraph, ProcessGraph

    frames = int(rate * seconds)
    graph = skin_graph(k, setup, rate, frames)
    first = [n for n in graph.nodes if n.executable != 'simulator_node']
    sims = [n for n in graph.nodes if n.executable == 'simulator_node']
    context = rclpy.Context()
    rclpy.init(context=context)
    executor = make_executor('events', context)
    monitors = [LabelMonitor(context=context, namespace=f'/skin{i}') for i in range(k)]
    for mon in monitors:
        executor.add_node(mon)
    spin = spin_period(executor, 0.05)
    workdir = tempfile.mkdtemp(prefix='bench_skins_')
    logfile = open(Path(workdir) / 'nodes.log', 'w')
    if mode == 'inprocess':
        runner = ComposedGraph(context, executor, workdir)
    else:
        runner = ProcessGraph(workdir, stdout=logfile, stderr=logfile)
    try:
        runner.start(first)
        deadline = time.monotonic() + 60.0
        while not all(mon.count_subscribers(f'/skin{i}/tactile/measurements') >= 1
                      and mon.count_publishers(f'/skin{i}/tactile/label') >= 1
                      for i, mon in enumerate(monitors)):
            runner.check()
            if time.monotonic() > deadline:
                raise RuntimeError('the classifiers did not come up')
            spin()
        started = runner.start(sims)
        pids = ({'bench (all nodes + monitors)': 'self'} if mode == 'inprocess' else
                dict({'bench (monitors)': 'self'},
                     **{spec.fqn: proc.pid for spec, proc in runner.procs}))
        # the CPU window opens when every skin's first frame has arrived (process start-up and
        # frame simulation excluded) and closes at the last sample taken while messages still
        # came; the run ends when every frame is labelled or nothing arrived for 3 s
        deadline = time.monotonic() + 60.0
        while not all(mon.records for mon in monitors):
            runner.check()
            if time.monotonic() > deadline:
                raise RuntimeError('no frames arrived')
            spin()

        def sample():
            return time.monotonic(), {name: cpu_seconds(pid) for name, pid in pids.items()}
        t0, cpu0 = sample()
        window = (t0, cpu0)
        next_sample = t0 + 0.5
        timeout = t0 + 3 * seconds + 60.0
        last, last_change = -1, time.monotonic()
        while time.monotonic() < timeout:
            spin()
            runner.check()
            done = sum(mon.matched for mon in monitors)
            arrived = sum(len(mon.records) for mon in monitors)   # truths or labels
            now = time.monotonic()
            if done >= k * frames:
                window = sample()
                break
            if arrived != last:
                last, last_change = arrived, now
            elif done > 0 and now - last_change > 3.0:
                break
            if now >= next_sample and now - last_change < 0.5:
                window, next_sample = sample(), now + 0.5
        wall = window[0] - t0
        cpu = {name: 100.0 * (window[1][name] - cpu0[name]) / wall for name in pids}
        overrun = None
        if mode == 'inprocess':
            overrun = sum(sim.counter.dropped.get('overrun', 0) for sim in started)
        reports = [mon.report() for mon in monitors]
    finally:
        if mode == 'inprocess':
            runner.close()
        else:
            runner.stop()
        release_executor(executor)           # before the monitors are destroyed
        for mon in monitors:
            mon.destroy_node()
        context.try_shutdown()
        logfile.close()
    import numpy as np
    lat = np.concatenate([r.latency_ms for r in reports]) if reports else np.array([])
    sizes = message_sizes(setup.m)
    per_skin = [dict(r.as_dict(), dropped=r.frames - r.labelled) for r in reports]
    rate_sum = sum(r['frames_per_s'] for r in per_skin)
    return {
        'k': k, 'mode': mode, 'target_rate_hz': rate, 'seconds': seconds, 'frames_per_skin': frames,
        'wall_s': wall, 'per_skin': per_skin,
        'rate_per_skin_hz': [r['frames_per_s'] for r in per_skin],
        'truth_frames': sum(r.frames for r in reports),
        'missing_truth': k * frames - sum(r.frames for r in reports),
        'unlabelled': sum(r.frames - r.labelled for r in reports),
        'duplicates': sum(r.duplicates for r in reports),
        'simulator_overrun_slots': overrun,
        'latency_p50_ms': float(np.percentile(lat, 50)) if lat.size else float('nan'),
        'latency_p99_ms': float(np.percentile(lat, 99)) if lat.size else float('nan'),
        'cpu_percent': cpu,
        'message_bytes': sizes,
        'bytes_per_s': {'image': rate_sum * sizes['image'],
                        'measurements': rate_sum * sizes['measurements']},
        'loadavg_before': None,
    }


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--skins', type=int, nargs='+', default=[1, 2, 4])
    p.add_argument('--modes', nargs='+', default=['inprocess', 'processes'],
                   choices=['inprocess', 'processes'])
    p.add_argument('--rate', type=float, default=1000.0,
                   help='frames per second per skin (default 1000)')
    p.add_argument('--seconds', type=float, default=60.0,
                   help='stream duration per run (default 60)')
    p.add_argument('--cache-dir', type=Path, default=demo.DEFAULT_CACHE)
    p.add_argument('--out', '--json', dest='out', default=None, metavar='JSON',
                   help='append this run to a results file (the docs quote '
                        'benchmarks/results/skins.json)')
    args = p.parse_args(argv)
    from benchlib import Recorder
    rec = Recorder('bench_skins', args)        # commit, date, CPU, load before/after, arguments

    def log(text):
        print(f'[bench] {text}', file=sys.stderr, flush=True)

    demo_args = demo.parse_args(['--quiet', '--cache-dir', str(args.cache_dir)])
    setup = demo.prepare(demo_args, log)
    results = []
    for k in args.skins:
        for mode in args.modes:
            before = loadavg()
            r = run(k, mode, setup, args.rate, args.seconds, log)
            r['loadavg_before'], r['loadavg_after'] = before, loadavg()
            results.append(r)
            rates = '/'.join(f'{x:.0f}' for x in r['rate_per_skin_hz'])
            cpu = ', '.join(f'{n} {c:.0f}%' for n, c in r['cpu_percent'].items())
            print(f"k={k} {mode:9s}: rate/skin {rates} Hz (target {args.rate:g}), "
                  f"unlabelled {r['unlabelled']}, missing truth {r['missing_truth']}, duplicates "
                  f"{r['duplicates']}, sim overrun slots {r['simulator_overrun_slots']}, latency "
                  f"p50 {r['latency_p50_ms']:.2f} ms p99 {r['latency_p99_ms']:.2f} ms, wall "
                  f"{r['wall_s']:.1f} s; bytes/s image {r['bytes_per_s']['image'] / 1e6:.2f} MB/s "
                  f"vs measurements {r['bytes_per_s']['measurements'] / 1e6:.3f} MB/s "
                  f"({r['message_bytes']['image']} vs {r['message_bytes']['measurements']} B/msg); "
                  f"CPU {cpu}; load {r['loadavg_before']} -> {r['loadavg_after']}", flush=True)
    fits = {}
    for mode in args.modes:
        ok = [r['k'] for r in results if r['mode'] == mode and r['unlabelled'] == 0
              and r['missing_truth'] == 0 and r['latency_p99_ms'] < GOAL_P99_MS]
        fits[mode] = max(ok) if ok else 0
        print(f'{mode}: at most {fits[mode]} skin(s) met the goal (0 unlabelled, p99 < '
              f'{GOAL_P99_MS:g} ms) of k = {args.skins}', flush=True)
    rec.save({'goal': {'unlabelled': 0, 'p99_ms_below': GOAL_P99_MS},
              'skins_meeting_goal': fits, 'runs': results})
    return 0


GOAL_P99_MS = 20.0


if __name__ == '__main__':
    sys.exit(main())
