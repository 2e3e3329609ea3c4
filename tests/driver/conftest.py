"""A ROS graph on a per-test context, and a fake skin on a pseudo-terminal (os.openpty)."""

import os
import threading
import time

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from tactile_common.ros.qos import LATCHED_QOS
from tactile_bringup.fake_device import FakeDevice, SkinFrames, open_pty, stream

PROBE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                       reliability=ReliabilityPolicy.RELIABLE)


@pytest.fixture
def graph():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    executor = SingleThreadedExecutor(context=ctx)

    class Graph:
        nodes = []

        def add(self, node):
            executor.add_node(node)
            self.nodes.append(node)
            return node

        def spin_until(self, cond, timeout, what):
            deadline = time.monotonic() + timeout
            while not cond():
                assert time.monotonic() < deadline, f'timed out after {timeout} s waiting for {what}'
                executor.spin_once(timeout_sec=0.01)

        def drain(self, seconds):
            deadline = time.monotonic() + seconds
            while time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.01)

        def probe(self, topics):
            """A node recording every message of ``topics`` ({name: type}) into ``.got[name]``."""
            node = self.add(Node('probe', context=ctx))
            node.got = {}
            for topic, msg_type in topics.items():
                node.got[topic] = []
                qos = LATCHED_QOS if topic.endswith('measurement_spec') else PROBE_QOS
                node.create_subscription(msg_type, topic, node.got[topic].append, qos)
            return node

    g = Graph()
    g.ctx = ctx
    g.executor = executor
    yield g
    for node in g.nodes:
        executor.remove_node(node)
        node.destroy_node()
    executor.shutdown()
    ctx.try_shutdown()


def test_frames(n_frames=12, n_side=8, seed=0):
    """Small synthetic skin frames (no contact simulation): distinct random forces per frame."""
    rng = np.random.default_rng(seed)
    images = (rng.random((n_frames, n_side, n_side)) * 0.02).astype(np.float32)
    return SkinFrames(images, [f'obj{k % 3}' for k in range(n_frames)])


test_frames.__test__ = False


class PtySkin:
    """A fake device on a fresh pty (optionally behind a symlink), written by a thread."""

    def __init__(self, device: FakeDevice, link=None):
        self.device = device
        self.master, self.slave, self.path = open_pty(link)
        self.sent = []
        self._thread = None
        self._stop = threading.Event()
        self.error = None

    def send(self, n_frames: int, rate_hz: float = 500.0, wait: bool = False):
        def run():
            try:
                stream(self.device, self.master, rate_hz, n_frames, self._stop, self.sent.append)
            except OSError as exc:   # unplugged while writing
                self.error = exc
        self._thread = threading.Thread(target=run, daemon=True)
        self._thread.start()
        if wait:
            self.join()
        return self

    def write(self, data: bytes):
        os.write(self.master, data)

    def join(self, timeout=30.0):
        if self._thread is not None:
            self._thread.join(timeout)
            assert not self._thread.is_alive(), 'fake device writer is stuck'

    def unplug(self):
        """Close the master side (what a driver sees when a USB device is pulled)."""
        self._stop.set()
        self.join()
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass

    @property
    def intact(self):
        return [s for s in self.sent if s.intact and s.payload_type != 3]


@pytest.fixture
def pty_skins():
    made = []

    def make(device, link=None):
        skin = PtySkin(device, link)
        made.append(skin)
        return skin
    yield make
    for skin in made:
        skin.unplug()
