"""End-to-end throughput and latency of simulator -> compressor -> classifier (64 x 64, m = 64).

Streams frames at a fixed rate for a fixed time through the same graph the live demo builds, in
one process (one executor) and as three processes, and prints dropped frames and the latency from
each frame's acquisition stamp to its label (p50/p99).

    .venv/bin/python benchmarks/bench_pipeline.py    # 1,000 frames/s for 60 s, both modes
    .venv/bin/python benchmarks/bench_pipeline.py --seconds 10 --modes inprocess --executors events
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from tactile_common.ros.env import apply_ros_defaults

apply_ros_defaults()

from tactile_bringup import demo  # noqa: E402  (after the ROS defaults)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--rate', type=float, default=1000.0, help='frames per second (default 1000)')
    p.add_argument('--seconds', type=float, default=60.0,
                   help='stream duration per mode (default 60)')
    p.add_argument('--modes', nargs='+', default=['inprocess', 'processes'],
                   choices=['inprocess', 'processes'])
    p.add_argument('--executors', nargs='+', choices=['events', 'single'],
                   default=['events', 'single'],
                   help="in-process executors to compare (default: rclpy's C++ EventsExecutor, "
                        "then "
                        'the Python SingleThreadedExecutor as the baseline)')
    p.add_argument('--json', default=None, help='also write the results as JSON')
    args = p.parse_args(argv)

    demo_args = demo.parse_args(['--quiet', '--rate', str(args.rate)])
    setup = demo.prepare(demo_args, lambda text: print(f'[bench] {text}', file=sys.stderr))
    frames = int(args.rate * args.seconds)
    # cycle the held-out touches for the whole run; every frame still gets its own stamp
    graph = demo.demo_graph(demo_args, setup).with_parameters(
        {'perturbations': setup.test_perturbations, 'max_frames': frames}, only='simulator_node')
    runs = [(f'inprocess/{ex}', ex) for ex in args.executors if 'inprocess' in args.modes]
    if 'processes' in args.modes:
        runs.append(('processes', None))
    results = {}
    for name, executor in runs:
        started = time.monotonic()
        if executor is not None:
            report = demo.run_in_process(graph, frames, None, args.seconds * 3 + 60.0, executor)
        else:
            report = demo.run_processes(graph, frames, None, args.seconds * 3 + 60.0)
        results[name] = dict(report.as_dict(), target_rate_hz=args.rate, frames_sent=frames,
                             wall_s=time.monotonic() - started)
        r = results[name]
        print(f"{name:17s} {r['frames']:7d} frames at {r['frames_per_s']:7.1f}/s (target "
              f"{args.rate:g}), dropped {frames - r['labelled']:5d}, duplicates {r['duplicates']}, "
              f"latency p50 {r['latency_p50_ms']:.3f} ms p99 {r['latency_p99_ms']:.3f} ms, "
              f"accuracy {r['accuracy']:.1%}", flush=True)
    if args.json:
        with open(args.json, 'w') as f:
            json.dump(results, f, indent=2)
    return 0


if __name__ == '__main__':
    sys.exit(main())
