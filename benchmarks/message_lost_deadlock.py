"""Why subscriptions do not register the middleware's ``message_lost`` event on Fast DDS.

    .venv/bin/python benchmarks/message_lost_deadlock.py [--modes raw-event raw-plain project]
        [--trials 10] [--concurrent 1] [--seconds 20]
        [--out benchmarks/results/message_lost_deadlock.json]

A publisher floods ``tactile/image`` (bursts of 50 64x64 images every ~1 ms, the contract's
reliable publisher QoS); subscriber processes with the contract's best-effort QoS, a ~0.1 ms
callback and rclpy's EventsExecutor lose most of it. Per mode, each trial runs ``--concurrent``
subscriber processes for ``--seconds`` (counted once every subscriber has printed its first
heartbeat: start-up on a loaded machine is neither flood nor wedge) and then sends SIGINT. A
subscriber is *wedged* when it prints no heartbeat for 5 s after its first, prints none within
60 s of its start, or has not exited 10 s after SIGINT; it is then asked for its stacks (SIGUSR1)
and killed. Modes:

- ``raw-event``: ``create_subscription(..., event_callbacks=SubscriptionEventCallbacks(
  message_lost=...))``, what ``Topic.subscription`` did before;
- ``raw-plain``: the same subscription without the event;
- ``project``: ``tactile_common.ros.topics.IMAGE.subscription`` as the nodes use it now.

Prints wedged / total per mode, the wedged ones' main-thread stack, and /proc/loadavg. Exit 0
iff no ``project`` subscriber wedged. (The deadlock: ros2/rmw_fastrtps#890; docs/reliability.md.)
"""

from __future__ import annotations

import argparse
import os
import select
import signal
import subprocess
import sys
import time

from tactile_common.ros.env import apply_ros_defaults

from benchlib import Recorder, add_out_argument

apply_ros_defaults()

HEARTBEAT_S = 0.5
SILENT_WEDGED_S = 5.0
STARTUP_S = 60.0
STOP_WEDGED_S = 10.0


def publisher() -> None:
    """Flood tactile/image until SIGINT/SIGTERM."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import Image

    from tactile_common.ros import topics

    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('flood_publisher')
    pub = topics.IMAGE.publisher(node)
    msg = Image(height=64, width=64, encoding='32FC1', step=256, data=bytes(64 * 64 * 4))
    while not stop:
        for _ in range(50):
            pub.publish(msg)
        time.sleep(0.001)
    node.destroy_node()
    rclpy.try_shutdown()


def subscriber(mode: str) -> None:
    """Subscribe the ``mode`` way and print a heartbeat every 0.5 s until SIGINT."""
    import rclpy
    from rclpy.event_handler import SubscriptionEventCallbacks
    from rclpy.experimental import EventsExecutor
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import Image

    from tactile_common.ros import topics
    from tactile_common.ros.diagnostics import DropCounter
    from tactile_common.stop_signals import enable_stack_dump

    enable_stack_dump()
    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(f'lossy_subscriber_{os.getpid()}')
    got = [0]
    lost = [0]

    def work(msg):
        got[0] += 1
        sum(range(2000))        # ~0.1 ms of work: the subscriber cannot keep up

    if mode == 'project':
        node.counter = DropCounter()
        sub = topics.IMAGE.subscription(node, work)
    else:
        events = SubscriptionEventCallbacks()
        if mode == 'raw-event':
            events.message_lost = lambda event: lost.__setitem__(0, event.total_count)
        sub = node.create_subscription(Image, topics.IMAGE.name, work,
                                       topics.IMAGE.subscriber_qos, event_callbacks=events)
    executor = EventsExecutor()
    executor.add_node(node)
    beat = time.monotonic()
    while not stop:
        executor.spin_once(timeout_sec=0.1)
        if time.monotonic() - beat > HEARTBEAT_S:
            beat = time.monotonic()
            if mode == 'project':
                lost[0] = sub.monitor.total_lost
            print(f'alive received={got[0]} lost={lost[0]}', flush=True)
    executor.remove_node(node)
    node.destroy_node()
    rclpy.try_shutdown()
    print(f'done received={got[0]} lost={lost[0]}', flush=True)


def start_publisher() -> subprocess.Popen:
    """The flood publisher, as a process."""
    return subprocess.Popen([sys.executable, __file__, '--role', 'pub'])


def stop_publisher(pub: subprocess.Popen) -> None:
    pub.send_signal(signal.SIGINT)
    try:
        pub.wait(timeout=10)
    except subprocess.TimeoutExpired:
        pub.kill()
        pub.wait()


def run_trial(mode: str, concurrent: int, seconds: float) -> list[dict]:
    """``concurrent`` subscribers for ``seconds``, then SIGINT; one result dict each."""
    procs = [subprocess.Popen([sys.executable, __file__, '--role', 'sub', '--mode', mode],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(concurrent)]
    started = time.monotonic()
    state = {p.pid: {'last': None, 'line': '', 'wedged': None} for p in procs}
    for p in procs:
        os.set_blocking(p.stdout.fileno(), False)

    def read(p):
        try:
            chunk = os.read(p.stdout.fileno(), 1 << 16).decode(errors='replace')
        except BlockingIOError:
            return
        beats = [line for line in chunk.splitlines() if line.startswith('alive')]
        if beats:       # (Fast DDS prints its own errors on stdout too)
            state[p.pid]['last'] = time.monotonic()
            state[p.pid]['line'] = beats[-1]

    def wedge(p, why):
        state[p.pid]['wedged'] = why
        p.send_signal(signal.SIGUSR1)
        time.sleep(1.0)
        p.kill()

    end = None      # set once every subscriber is up
    while end is None or time.monotonic() < end:
        live = [p for p in procs if p.poll() is None and state[p.pid]['wedged'] is None]
        if not live:
            break
        select.select([p.stdout for p in live], [], [], 0.5)
        for p in live:
            read(p)
            last = state[p.pid]['last']
            if last is None and time.monotonic() - started > STARTUP_S:
                wedge(p, f'no first heartbeat within {STARTUP_S:g} s')
            elif last is not None and time.monotonic() - last > SILENT_WEDGED_S:
                wedge(p, f'no heartbeat for {SILENT_WEDGED_S:g} s')
        if end is None and all(s['last'] is not None or s['wedged'] for s in state.values()):
            end = time.monotonic() + seconds
    for p in procs:
        if p.poll() is None and state[p.pid]['wedged'] is None:
            p.send_signal(signal.SIGINT)
    results = []
    for p in procs:
        try:
            out, err = p.communicate(timeout=STOP_WEDGED_S)
        except subprocess.TimeoutExpired:
            wedge(p, f'still running {STOP_WEDGED_S:g} s after SIGINT')
            out, err = p.communicate()
        s = state[p.pid]
        lines = (out or '').splitlines()
        s['line'] = lines[-1] if lines else s['line']
        main_stack = ''
        if s['wedged']:
            marker = err.find('Current '
                              'thread') if 'Current thread' in err else err.rfind('Thread 0x')
            main_stack = err[marker:marker + 1500] if marker >= 0 else err[-1500:]
        results.append({'mode': mode, 'wedged': s['wedged'], 'returncode': p.returncode,
                        'last_line': s['line'], 'stack': main_stack})
    return results


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--role', choices=['bench', 'pub', 'sub'], default='bench',
                    help=argparse.SUPPRESS)
    ap.add_argument('--mode', default='project', help=argparse.SUPPRESS)
    ap.add_argument('--modes', nargs='+', default=['raw-event', 'raw-plain', 'project'],
                    choices=['raw-event', 'raw-plain', 'project'])
    ap.add_argument('--trials', type=int, default=10)
    ap.add_argument('--concurrent', type=int, default=1)
    ap.add_argument('--seconds', type=float, default=20.0)
    add_out_argument(ap, 'message_lost_deadlock')
    args = ap.parse_args(argv)
    if args.role == 'pub':
        publisher()
        return 0
    if args.role == 'sub':
        subscriber(args.mode)
        return 0

    from tqdm import tqdm

    load = [open('/proc/loadavg').read().strip()]
    pub = start_publisher()
    summary = {}
    try:
        for mode in args.modes:
            results = []
            for _ in tqdm(range(args.trials), desc=mode, unit='trial'):
                results += run_trial(mode, args.concurrent, args.seconds)
            wedged = [r for r in results if r['wedged']]
            summary[mode] = {'wedged': len(wedged), 'total': len(results), 'results': results}
            print(f'{mode}: wedged {len(wedged)} of {len(results)} subscribers '
                  f'({args.seconds:g} s each, {args.concurrent} at a time)', flush=True)
            for r in wedged[:2]:
                print(f'  {r["wedged"]}; last: {r["last_line"]}\n  ' +
                      r['stack'].replace('\n', '\n  '), flush=True)
    finally:
        stop_publisher(pub)
    load.append(open('/proc/loadavg').read().strip())
    print(f'loadavg: {load[0]} -> {load[1]}')
    Recorder('message_lost_deadlock', args).save({'loadavg': load, 'modes': summary})
    return 1 if summary.get('project', {}).get('wedged') else 0


if __name__ == '__main__':
    sys.exit(main())
