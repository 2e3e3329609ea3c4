"""Serial skin driver: sustained 64 x 64 frame rate through a pty, and bytes/s raw vs compressed.

Three processes, as on a robot: ``fake_device --pty`` (the skin), ``serial_driver_node`` (reads
the pty, publishes), and this script (subscribes, raw CDR bytes, counts per second).

1. ``rate``: the device writes 64 x 64 float32 frames as fast as the pty takes them (the pty
   back-pressures the writer when the driver falls behind), for ``--seconds``; prints the median
   of the per-second frame counts on ``tactile/image``. Baseline in the same run: the decoder
   alone reading the same device through a pty in this process (no ROS).
2. ``bytes``: at ``--bytes-rate`` Hz, for each mode (raw f32 image, raw u16 counts, measurements
   m = 64 and m = 1024): bytes/s on the wire (the driver's ``bytes_read``) and on the topics
   (serialized CDR message sizes of ``tactile/image`` or ``tactile/measurements``).

    .venv/bin/python benchmarks/bench_serial_driver.py [--seconds 10] \
        [--out benchmarks/results/bench_serial_driver.json]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from tactile_common.ros.env import apply_ros_defaults

from benchlib import Recorder, add_out_argument

apply_ros_defaults()

import numpy as np  # noqa: E402

BIN = Path(sys.executable).parent


def loadavg() -> str:
    return Path('/proc/loadavg').read_text().strip()


def start_device(link: Path, *extra) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, '-m', 'tactile_bringup.fake_device', '--pty', '--link',
                             str(link), '--objects', 'banana', 'cracker_box', 'racquetball',
                             '--poses-per-object', '4', *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    line = proc.stdout.readline()
    if not line.startswith('fake_device: '):
        proc.kill()
        raise RuntimeError(f'fake_device did not start: {line!r}')
    return proc


def stop(proc: subprocess.Popen) -> None:
    proc.terminate()
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def decoder_only_rate(seconds: float) -> float:
    """Frames/s of FrameDecoder reading a flat-out fake device through a pty (no ROS)."""
    from tactile_bringup.fake_device import FakeDevice, open_pty, simulate, stream
    from tactile_driver.core.frame import FrameDecoder
    frames = simulate(['banana', 'cracker_box', 'racquetball'], 64, 4)
    master, slave, path = open_pty()
    stop_ev = threading.Event()
    writer = threading.Thread(target=lambda: stream(FakeDevice(frames), master, 0.0, 0, stop_ev),
                              daemon=True)
    import serial
    ser = serial.Serial(path, timeout=0.05)
    writer.start()
    dec = FrameDecoder()
    n, t0 = 0, time.monotonic()
    while time.monotonic() - t0 < seconds:
        n += len(dec.feed(ser.read(max(1, ser.in_waiting))))
    rate = n / (time.monotonic() - t0)
    stop_ev.set()
    ser.close()
    os.close(slave)
    writer.join(5)
    os.close(master)
    return rate


class Counter:
    """Counts messages and serialized bytes per topic (raw subscriptions: no deserialisation)."""

    def __init__(self, node, topics):
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import Image
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                         reliability=ReliabilityPolicy.RELIABLE)
        self.events = {t: [] for t in topics}   # (monotonic time, bytes)
        for t in topics:
            node.create_subscription(Image, t, lambda raw, t=t: self.events[t].append(
                (time.monotonic(), len(raw))), qos, raw=True)


def spin_for(executor, seconds, cond=None):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
        if cond is not None and cond():
            return True
    return cond is None


def driver_bytes_read(executor, node, diag) -> int:
    """Latest bytes_read the driver reported on /diagnostics."""
    diag.clear()
    spin_for(executor, 15.0, lambda: bool(diag))
    if not diag:
        raise RuntimeError("no /diagnostics from serial_driver_node within 15 s")
    for st in diag[-1].status:
        for kv in st.values:
            if kv.key == 'bytes_read':
                return int(kv.value)
    raise RuntimeError('no bytes_read on /diagnostics')


def run(args) -> dict:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    results = {'loadavg_start': loadavg(), 'seconds': args.seconds}
    print(f'loadavg {results["loadavg_start"]}', flush=True)
    base = decoder_only_rate(min(args.seconds, 5.0))
    results['decoder_only_fps'] = base
    print(f'decoder alone through a pty (no ROS): {base:.0f} frames/s (64 x 64 float32)',
          flush=True)

    rclpy.init()
    node = Node('bench_serial_driver')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    counter = Counter(node, ['/tactile/image', '/tactile/measurements'])
    diag = []
    node.create_subscription(DiagnosticArray, '/diagnostics',
                             lambda m: diag.append(m)
                             if any('serial_driver' in s.name for s in m.status)
                             else None, 10)
    tmp = Path(tempfile.mkdtemp(prefix='bench_serial_'))

    def with_driver(link, fn):
        drv = subprocess.Popen([str(BIN / 'serial_driver_node'), '--ros-args', '-p',
                                f'port:={link}', '-p', 'reconnect_min_s:=0.02'],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            return fn()
        finally:
            stop(drv)

    # 1. sustained rate
    link = tmp / 'skin_rate'
    dev = start_device(link, '--rate', '0')

    def measure_rate():
        ev = counter.events['/tactile/image']
        if not spin_for(executor, 30.0, lambda: len(ev) > 50):
            raise RuntimeError('no frames from the driver')
        ev.clear()
        t0 = time.monotonic()
        spin_for(executor, args.seconds)
        times = np.array([t for t, _ in ev]) - t0
        per_s = np.bincount(times[(times >= 0) & (times < int(args.seconds))].astype(int),
                            minlength=int(args.seconds))
        return per_s
    per_s = with_driver(link, measure_rate)
    stop(dev)
    results['driver_fps_per_second'] = per_s.tolist()
    results['driver_fps_median'] = float(np.median(per_s))
    results['driver_vs_decoder_only'] = results['driver_fps_median'] / base
    print(f'driver -> tactile/image, 64 x 64 float32 through a pty: median {np.median(per_s):.0f} '
          f'frames/s (per-second counts {per_s.tolist()}; {results["driver_vs_decoder_only"]:.2f} '
          f'x the decoder alone)', flush=True)

    # 2. bytes per second, raw vs compressed
    modes = [('raw f32 64x64', [], '/tactile/image'),
             ('raw u16 64x64', ['--encoding', 'u16'], '/tactile/image'),
             ('measurements m=64', ['--measurements', '64'], '/tactile/measurements'),
             ('measurements m=1024', ['--measurements', '1024'], '/tactile/measurements')]
    results['bytes'] = {}
    for name, extra, topic in modes:
        link = tmp / f'skin_{len(results["bytes"])}'
        dev = start_device(link, '--rate', str(args.bytes_rate), *extra)

        def measure_bytes():
            ev = counter.events[topic]
            if not spin_for(executor, 30.0, lambda: len(ev) > 10):
                raise RuntimeError(f'{name}: no messages on {topic}')
            w0 = driver_bytes_read(executor, node, diag)
            ev.clear()
            t0 = time.monotonic()
            spin_for(executor, args.bytes_seconds)
            w1 = driver_bytes_read(executor, node, diag)
            t1 = time.monotonic()
            msgs = [(t, b) for t, b in ev if t <= t0 + args.bytes_seconds]
            return ((w1 - w0) / (t1 - t0), sum(b for _, b in msgs) / args.bytes_seconds,
                    len(msgs) / args.bytes_seconds)
        wire, topic_bps, rate = with_driver(link, measure_bytes)
        stop(dev)
        results['bytes'][name] = {'wire_bytes_per_s': wire, 'topic_bytes_per_s': topic_bps,
                                  'messages_per_s': rate, 'topic': topic,
                                  'wire_bytes_per_message': wire / rate,
                                  'topic_bytes_per_message': topic_bps / rate}
        print(f'{name:20s} at {args.bytes_rate:g} Hz: wire {wire / 1e3:9.1f} kB/s, {topic} '
              f'{topic_bps / 1e3:9.1f} kB/s ({rate:.1f} msg/s; {wire / rate:.0f} B/frame on the '
              f'wire, {topic_bps / rate:.0f} B/message)', flush=True)
    raw = results['bytes']['raw f32 64x64']
    for name in ('measurements m=64', 'measurements m=1024'):
        r = results['bytes'][name]
        r['wire_ratio_vs_raw_f32'] = raw['wire_bytes_per_s'] / r['wire_bytes_per_s']
        r['topic_ratio_vs_raw_f32'] = raw['topic_bytes_per_s'] / r['topic_bytes_per_s']
        print(f'{name}: {r["wire_ratio_vs_raw_f32"]:.1f} x fewer bytes on the wire, '
              f'{r["topic_ratio_vs_raw_f32"]:.1f} x fewer on the topic than raw float32')
    results['loadavg_end'] = loadavg()
    print(f'loadavg {results["loadavg_end"]}', flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return results


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--seconds', type=float, default=10.0, help='rate measurement (default 10)')
    p.add_argument('--bytes-rate', type=float, default=100.0, help='device rate for bytes/s (Hz)')
    p.add_argument('--bytes-seconds', type=float, default=5.0)
    add_out_argument(p, 'bench_serial_driver')
    args = p.parse_args(argv)
    results = run(args)
    Recorder('bench_serial_driver', args).save(results)
    return 0


if __name__ == '__main__':
    sys.exit(main())
