"""Reliability: ``record`` under signals it gets in real life, mid-stream.

(The tools' own tests cover SIGINT/SIGTERM after the stream is acknowledged and SIGKILL with
per-message flushing.) Here the stream is still running when the signal arrives:

* SIGINT / SIGTERM / a double SIGINT mid-stream -> exit 0, a complete bag (metadata.yaml, readable
  by plain rosbags) holding exactly what the recorder reports, and that is an in-order, byte-exact
  PREFIX of what the publisher sent on each topic (nothing reordered, duplicated or corrupted);
* SIGKILL mid-stream with the default 1 s flushing -> no metadata.yaml (documented), and
  ``record --recover`` yields an in-order, byte-exact prefix of the sent stream that contains at
  least every message seen on disk before the kill (the file only grows by complete chunks);
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import Image
from std_msgs.msg import Header

from tactile_common.ros.conversions import array_to_image, ns_to_stamp, stamp_to_ns
from tactile_tools.io.bag_record import recover_bag

from helpers.graph import spin_until

pytestmark = pytest.mark.processes

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
LOSSLESS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
IMG, LAB = '/relrec/image', '/relrec/label'


@pytest.fixture
def ros(graph):
    """One node on the test's graph (helpers.graph.RosGraph) and the graph's executor."""
    return graph.add(Node('rel_record_pub', context=graph.ctx)), graph.executor


@pytest.fixture
def procs():
    started = []
    yield started
    for p in started:
        if p.poll() is None:
            p.kill()
        p.wait(timeout=10)


def start_record(procs, bag, *extra):
    env = dict(os.environ)  # conftest: LOCALHOST, this test's ROS_DOMAIN_ID, ROS_LOG_DIR
    assert env.get('ROS_AUTOMATIC_DISCOVERY_RANGE') == 'LOCALHOST'
    p = subprocess.Popen([sys.executable, '-m', 'tactile_tools.record', '-o', str(bag),
                          '--topics', IMG, LAB, *extra],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    procs.append(p)
    return p


def frame(i):
    return np.full((64, 64), i * 1e-4, np.float32) + np.arange(64, dtype=np.float32)[None] * 1e-6


class Stream:
    """Publishes image + label pairs, numbered; remembers the sent stamps in order."""

    def __init__(self, node):
        self.img = node.create_publisher(Image, IMG, LOSSLESS)
        self.lab = node.create_publisher(Header, LAB, LOSSLESS)
        self.sent = 0

    def matched(self, proc):
        assert proc.poll() is None, f'record exited early: {proc.communicate()}'
        return self.img.get_subscription_count() > 0 and self.lab.get_subscription_count() > 0

    def publish(self, count):
        for _ in range(count):
            i = self.sent
            stamp = ns_to_stamp(1_000_000_000 + i * 1_000_000)
            self.img.publish(array_to_image(frame(i), stamp, 'tactile_skin'))
            self.lab.publish(Header(stamp=stamp, frame_id=f'label{i}'))
            self.sent += 1


def bag_content(path):
    with AnyReader([Path(path)], default_typestore=TYPESTORE) as reader:
        out = {IMG: [], LAB: []}
        for c, _, raw in reader.messages():
            out[c.topic].append(reader.deserialize(raw, c.msgtype))
        return out


def assert_exact_prefix(content, sent):
    imgs, labs = content[IMG], content[LAB]
    assert len(imgs) <= sent and len(labs) <= sent
    for i, m in enumerate(imgs):
        assert stamp_to_ns(m.header.stamp) == 1_000_000_000 + i * 1_000_000, \
            f'image {i} out of order'
        assert np.array_equal(m.data.view('<f4').reshape(64, 64), frame(i)), f'image {i} corrupted'
    for i, m in enumerate(labs):
        assert m.frame_id == f'label{i}', f'label {i} out of order or corrupted'


def _wait_recording(executor, stream, rec, bag):
    spin_until(executor, lambda: stream.matched(rec), 20.0, 'the recorder to subscribe both topics')


@pytest.mark.parametrize('sigs',
                         [[signal.SIGINT], [signal.SIGTERM], [signal.SIGINT, signal.SIGINT]],
                         ids=['SIGINT', 'SIGTERM', 'double_SIGINT'])
def test_signal_mid_stream_closes_a_complete_bag(ros, procs, tmp_path, sigs):
    node, executor = ros
    bag = tmp_path / 'bag'
    stream = Stream(node)
    rec = start_record(procs, bag)
    _wait_recording(executor, stream, rec, bag)
    stream.publish(150)
    for s in sigs:          # the stream is not acknowledged yet: samples are in flight
        rec.send_signal(s)
    stream.publish(50)
    _, err = rec.communicate(timeout=30)
    assert rec.returncode == 0, err
    assert (bag / 'metadata.yaml').is_file(), err
    content = bag_content(bag)
    assert_exact_prefix(content, stream.sent)
    total = len(content[IMG]) + len(content[LAB])
    m = re.search(r'wrote (\d+) messages', err)
    assert m and int(m.group(1)) == total, err
    assert total > 0


_PROBES = [0]


def _on_disk(bag, tmp_path, counter=_PROBES):
    """Messages of the unfinished bag that are already in complete chunks on disk."""
    if not any(bag.glob('*.mcap')):
        return 0
    counter[0] += 1
    counts = recover_bag(bag, tmp_path / f'probe{counter[0]}')
    return counts.get(IMG, 0)


def test_sigkill_mid_stream_recovers_an_exact_prefix(ros, procs, tmp_path):
    node, executor = ros
    bag = tmp_path / 'bag'
    stream = Stream(node)
    rec = start_record(procs, bag)   # default --flush-interval 1 s
    _wait_recording(executor, stream, rec, bag)
    seen = [0]

    def flushed_some():
        stream.publish(5)
        seen[0] = _on_disk(bag, tmp_path)
        return seen[0] > 0
    spin_until(executor, flushed_some, 20.0, 'the recorder to flush a first chunk')
    stream.publish(100)            # more in flight / in the open chunk when the kill lands
    rec.kill()
    rec.wait(timeout=10)
    assert not (bag / 'metadata.yaml').exists()   # documented: no metadata after SIGKILL

    fixed = tmp_path / 'fixed'
    res = subprocess.run([sys.executable, '-m', 'tactile_tools.record', '--recover', str(bag),
                          '-o', str(fixed)], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    content = bag_content(fixed)
    assert_exact_prefix(content, stream.sent)
    assert len(content[IMG]) >= seen[0], 'messages that were on disk before the kill were lost'
