"""``tactile record`` stops when it is told to: ``--duration D`` gives a bag spanning D seconds
(counted from the first message, not from the start of a discovery that may take seconds), and
SIGINT ends the recording at the signal, with a stream still flowing (no seconds of drain)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rosbags.rosbag2 import Reader
from std_msgs.msg import String

from tactile_common.ros.qos import PUBLISHER_QOS

pytestmark = [pytest.mark.processes, pytest.mark.slow]

TACTILE = str(Path(sys.executable).parent / 'tactile')
TOPIC = '/rs/chatter'
RATE_HZ = 100.0


@pytest.fixture
def stream():
    """A 100 Hz String stream on TOPIC, published from a thread until the test ends."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(os.environ['ROS_DOMAIN_ID']))
    node = rclpy.create_node('rs_talker', context=ctx)
    pub = node.create_publisher(String, TOPIC, PUBLISHER_QOS)
    count = [0]

    def tick():
        count[0] += 1
        pub.publish(String(data=str(count[0])))
    node.create_timer(1.0 / RATE_HZ, tick)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    done = threading.Event()
    thread = threading.Thread(target=lambda: [executor.spin_once(timeout_sec=0.01)
                                              for _ in iter(done.is_set, True)], daemon=True)
    thread.start()
    yield pub
    done.set()
    thread.join(timeout=10)
    executor.shutdown()
    node.destroy_node()
    ctx.try_shutdown()


def receive_times(bag) -> list[int]:
    with Reader(bag) as reader:
        return [t for _, t, _ in reader.messages()]


def record(bag, *args):
    return subprocess.Popen([TACTILE, 'record', '-o', str(bag), '--topics', TOPIC, *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_duration_is_the_span_of_the_bag(stream, tmp_path):
    bag = tmp_path / 'bag'
    proc = record(bag, '--duration', '2')
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    times = receive_times(bag)
    span = (times[-1] - times[0]) / 1e9
    assert 2.0 - 3 / RATE_HZ <= span <= 2.0, f'bag spans {span:.3f} s for --duration 2\n{err}'
    assert f'wrote {len(times)} messages' in err


def test_sigint_ends_the_recording_at_the_signal(stream, tmp_path):
    bag = tmp_path / 'bag'
    proc = record(bag)
    deadline = time.monotonic() + 30
    while stream.get_subscription_count() == 0:
        assert time.monotonic() < deadline and proc.poll() is None, 'the recorder never subscribed'
        time.sleep(0.05)
    time.sleep(1.0)                      # a second of stream in the bag
    signalled_ns = time.time_ns()
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=3.0)   # the drain used to run 5 s of a live stream
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail('record still running 3 s after SIGINT with a stream flowing')
    assert proc.returncode == 0, err
    times = receive_times(bag)
    assert len(times) >= RATE_HZ / 2, err
    late = (times[-1] - signalled_ns) / 1e9
    assert late <= 0.1, f'the bag goes on {late:.3f} s after SIGINT'
