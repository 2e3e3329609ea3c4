"""The floor under every node's cost: CPU per message of bare rclpy nodes, no project code.

A bare publisher (one rclpy timer at ``--rate`` Hz publishing one pre-built 64 x 64 32FC1
``sensor_msgs/Image``) and a bare subscriber (a callback that only counts) run as two processes
with the project's QoS, ROS defaults and Fast DDS profile, for each executor / subscription kind
the nodes can use:

- ``events``: rclpy's C++ EventsExecutor, spun as the nodes spin it
  (``tactile_common.ros.middleware.rclpy_events.spin_until``), message deserialised;
- ``events_raw``: the same with a raw subscription (CDR bytes, nothing deserialised);
- ``events_raw_info``: raw, and the callback takes the message info too (as the nodes' callbacks
  do, for the publisher's sequence numbers);
- ``single``: the Python SingleThreadedExecutor, message deserialised;
- ``paced_thread``: the publisher publishes from a Python thread that sleeps until each frame's
  deadline instead of an rclpy timer (its executor only spins idle); raw subscriber.

Each process measures its own CPU (user + system, all threads: ``resource.getrusage``) over the
messages of the window after a warm-up, so the cost is CPU seconds / messages in one process.
What a node of the project costs beyond this floor is its own plumbing; what this floor costs is
rclpy's and the middleware's, which no node can go below without leaving rclpy.

    .venv/bin/python benchmarks/bench_rclpy_floor.py --seconds 10 \
        --out benchmarks/results/rclpy_floor.json
"""

from __future__ import annotations

import argparse
import inspect
import json
import resource
import subprocess
import sys
import threading
import time
from pathlib import Path

from tactile_common.ros.env import apply_ros_defaults

apply_ros_defaults()

sys.path.insert(0, str(Path(__file__).resolve().parent))     # benchlib

VARIANTS = {'events': ('events', False, False), 'events_raw': ('events', True, False),
            'events_raw_info': ('events', True, True), 'single': ('single', False, False),
            'paced_thread': ('events', True, False)}
SIDE = 64
TOPIC = 'floor/image'


def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _context():
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    return rclpy


def run_publisher(args) -> int:
    """Publish at ``args.rate`` until ``args.seconds`` after the warm-up; print one JSON line."""
    import numpy as np
    from sensor_msgs.msg import Image

    from tactile_common.ros.middleware.rclpy_events import make_executor, spin_until
    from tactile_common.ros.qos import PUBLISHER_QOS

    rclpy = _context()
    node = rclpy.create_node('floor_publisher', enable_rosout=False,
                             start_parameter_services=False)
    pub = node.create_publisher(Image, TOPIC, PUBLISHER_QOS)
    msg = Image(height=SIDE, width=SIDE, encoding='32FC1', step=4 * SIDE,
                data=np.zeros(SIDE * SIDE, np.float32).tobytes())
    state = {'n': 0, 'mark': None}

    def tick():
        msg.header.stamp = node.get_clock().now().to_msg()
        pub.publish(msg)
        state['n'] += 1

    if args.paced:
        def pace():
            period, due = 1.0 / args.rate, time.monotonic()
            while not done.is_set():
                due += period
                delay = due - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                else:
                    due = time.monotonic()      # late: no burst to catch up
                tick()
        done = threading.Event()
        threading.Thread(target=pace, daemon=True).start()
    else:
        node.create_timer(1.0 / args.rate, tick)
    executor = make_executor(args.executor)
    executor.add_node(node)
    start = time.monotonic()
    spin_until(executor, lambda: pub.get_subscription_count() > 0
               and time.monotonic() - start > args.warmup)
    state['mark'] = (_cpu_s(), state['n'], time.monotonic())
    spin_until(executor, lambda: time.monotonic() - state['mark'][2] >= args.seconds + 1.0)
    cpu0, n0, t0 = state['mark']
    cpu, n, t = _cpu_s(), state['n'], time.monotonic()
    if args.paced:
        done.set()
    print(json.dumps({'role': 'publisher', 'messages': n - n0, 'rate_hz': (n - n0) / (t - t0),
                      'cpu_us_per_msg': 1e6 * (cpu - cpu0) / max(1, n - n0)}))
    node.destroy_node()
    rclpy.shutdown()
    return 0


def run_subscriber(args) -> int:
    """Count messages; after the warm-up, measure CPU over ``args.seconds``; print one JSON line."""
    from sensor_msgs.msg import Image

    from tactile_common.ros.middleware.rclpy_events import make_executor, spin_until
    from tactile_common.ros.qos import SENSOR_SUBSCRIBER_QOS

    rclpy = _context()
    node = rclpy.create_node('floor_subscriber', enable_rosout=False,
                             start_parameter_services=False)
    count = [0]

    def on_message(msg):
        count[0] += 1

    def on_message_and_info(msg, info=None):
        count[0] += 1

    # two required parameters make rclpy take the message info; the EventsExecutor then calls
    # the callback with one (msg, info) tuple (tactile_common.ros.middleware.rclpy_events)
    if args.info:
        callback = on_message_and_info
        callback.__signature__ = inspect.Signature([
            inspect.Parameter(name, inspect.Parameter.POSITIONAL_ONLY) for name in ('m', 'i')])
    else:
        callback = on_message
    node.create_subscription(Image, TOPIC, callback, SENSOR_SUBSCRIBER_QOS, raw=args.raw)
    executor = make_executor(args.executor)
    executor.add_node(node)
    start = time.monotonic()
    spin_until(executor, lambda: count[0] > 0 and time.monotonic() - start > args.warmup)
    cpu0, n0, t0 = _cpu_s(), count[0], time.monotonic()
    spin_until(executor, lambda: time.monotonic() - t0 >= args.seconds)
    cpu1, n1, t1 = _cpu_s(), count[0], time.monotonic()
    print(json.dumps({'role': 'subscriber', 'messages': n1 - n0, 'rate_hz': (n1 - n0) / (t1 - t0),
                      'cpu_us_per_msg': 1e6 * (cpu1 - cpu0) / max(1, n1 - n0)}))
    node.destroy_node()
    rclpy.shutdown()
    return 0


def measure(variant: str, args) -> dict:
    """One publisher and one subscriber process of ``variant``; their JSON lines."""
    executor, raw, info = VARIANTS[variant]
    common = [sys.executable, __file__, '--seconds', str(args.seconds), '--rate', str(args.rate),
              '--warmup', str(args.warmup), '--executor', executor]
    sub = subprocess.Popen(common + ['--role', 'sub'] + (['--raw'] if raw else [])
                           + (['--info'] if info else []),
                           stdout=subprocess.PIPE, text=True)
    pub = subprocess.Popen(common + ['--role', 'pub']
                           + (['--paced'] if variant == 'paced_thread' else []),
                           stdout=subprocess.PIPE, text=True)
    limit = args.warmup + args.seconds + 60
    out_sub, _ = sub.communicate(timeout=limit)
    out_pub, _ = pub.communicate(timeout=limit)
    if sub.returncode or pub.returncode:
        raise RuntimeError(f'{variant}: publisher exit {pub.returncode}, '
                           f'subscriber exit {sub.returncode}')
    return {'publisher': json.loads(out_pub.strip().splitlines()[-1]),
            'subscriber': json.loads(out_sub.strip().splitlines()[-1])}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--seconds', type=float, default=10.0, help='measuring window per process')
    p.add_argument('--rate', type=float, default=1000.0, help='publishing rate, Hz')
    p.add_argument('--warmup', type=float, default=3.0, help='seconds before the window')
    p.add_argument('--variants', nargs='+', choices=sorted(VARIANTS), default=list(VARIANTS))
    p.add_argument('--role', choices=('pub', 'sub'), help=argparse.SUPPRESS)
    p.add_argument('--executor', default='events', help=argparse.SUPPRESS)
    p.add_argument('--raw', action='store_true', help=argparse.SUPPRESS)
    p.add_argument('--info', action='store_true', help=argparse.SUPPRESS)
    p.add_argument('--paced', action='store_true', help=argparse.SUPPRESS)
    p.add_argument('--out', help='append the run to this results JSON (benchlib)')
    args = p.parse_args(argv)
    if args.role == 'pub':
        return run_publisher(args)
    if args.role == 'sub':
        return run_subscriber(args)
    from benchlib import Recorder
    rec = Recorder('bench_rclpy_floor', args)
    results = {}
    for variant in args.variants:
        results[variant] = measure(variant, args)
        r = results[variant]
        print(f"{variant:15s} publisher {r['publisher']['cpu_us_per_msg']:6.1f} us/msg "
              f"({r['publisher']['rate_hz']:.0f} Hz)   subscriber "
              f"{r['subscriber']['cpu_us_per_msg']:6.1f} us/msg "
              f"({r['subscriber']['rate_hz']:.0f} Hz)", flush=True)
    rec.save(results)
    return 0


if __name__ == '__main__':
    sys.exit(main())
