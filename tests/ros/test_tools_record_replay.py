"""record / replay / recover / read_recorded_bag against real nodes and real subprocesses."""

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader
from rosbags.rosbag2.errors import ReaderError
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import Image
from std_msgs.msg import Header, String

from tactile_common.core.errors import InvalidFileError
from tactile_common.ros.conversions import array_to_image, label_header, ns_to_stamp, pose_stamped
from tactile_common.ros.qos import LATCHED_QOS, PUBLISHER_QOS
from tactile_sim.io.recorded_bag import read_recorded_bag
from tactile_tools.io.bag_record import BagRecorder, make_qos, recover_bag

from helpers.graph import spin_until

pytestmark = pytest.mark.processes

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
LOSSLESS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
LATCHED_SUB = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
CLASSES = ('banana', 'cup', 'drill')


@pytest.fixture
def ros(graph):
    """One node on the test's graph (helpers.graph.RosGraph) and the graph's executor."""
    return graph.add(Node('tools_test', context=graph.ctx)), graph.executor


@pytest.fixture
def procs():
    """Started subprocesses; every one is killed in teardown."""
    started = []
    yield started
    for p in started:
        if p.poll() is None:
            p.kill()
        p.wait(timeout=10)


def start(procs, module, *args):
    env = dict(os.environ)  # conftest: LOCALHOST discovery, the test's domain, ROS_LOG_DIR
    p = subprocess.Popen([sys.executable, '-m', f'tactile_tools.{module}', *map(str, args)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    procs.append(p)
    return p


def wait_matched(executor, pub, proc, timeout=15.0):
    def matched():
        assert proc.poll() is None, f'process exited early: {proc.communicate()}'
        return pub.get_subscription_count() > 0
    spin_until(executor, matched, timeout, f'a subscriber on {pub.topic_name}')


def frame(i, n=8):
    return (np.arange(n * n, dtype=np.float32).reshape(n, n) * 1e-4 + i).astype(np.float32)


def publish_images(pub, count):
    """Publish ``count`` images and wait until the (reliable) subscribers acknowledged all."""
    for i in range(count):
        pub.publish(array_to_image(frame(i), ns_to_stamp(1_000_000 * (i + 1)), 'tactile_skin'))
    assert pub.wait_for_all_acked(Duration(seconds=10))


def bag_messages(path, topic):
    """(timestamp, raw bytes, message) of ``topic`` read with plain rosbags."""
    with AnyReader([Path(path)], default_typestore=TYPESTORE) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [(t, bytes(raw), reader.deserialize(raw, c.msgtype))
                for c, t, raw in reader.messages(connections=conns)]


def stop_recorder(proc, sig=signal.SIGINT):
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err
    return err


def test_record_then_replay_delivers_identical_payloads(ros, procs, tmp_path):
    node, executor = ros
    bag = tmp_path / 'bag'
    image_pub = node.create_publisher(Image, '/rr/image', PUBLISHER_QOS)
    spec_pub = node.create_publisher(String, '/rr/spec', LATCHED_QOS)
    spec_pub.publish(String(data='{"kind": "sbhe"}'))  # before the recorder exists: latched
    rec = start(procs, 'record', '-o', bag, '--topics', '/rr/image', '/rr/spec',
                '--flush-interval', '0')
    wait_matched(executor, image_pub, rec)
    wait_matched(executor, spec_pub, rec)
    publish_images(image_pub, 40)
    assert spec_pub.wait_for_all_acked(Duration(seconds=10))
    err = stop_recorder(rec, signal.SIGINT)
    assert 'wrote 41 messages' in err

    # Readable with rosbags alone; QoS offers recorded; content and order preserved.
    recorded = bag_messages(bag, '/rr/image')
    assert [m.header.stamp.nanosec for _, _, m in recorded] == [1_000_000 * (i + 1)
                                                                for i in range(40)]
    for i, (_, _, m) in enumerate(recorded):
        assert np.array_equal(m.data.view('<f4').reshape(8, 8), frame(i))
    assert [m.data for _, _, m in bag_messages(bag, '/rr/spec')] == ['{"kind": "sbhe"}']
    with Reader(bag) as reader:
        offers = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    assert offers['/rr/spec'][0].durability.name == 'TRANSIENT_LOCAL'
    assert offers['/rr/image'][0].reliability.name == 'RELIABLE'

    node.destroy_publisher(image_pub)
    node.destroy_publisher(spec_pub)  # else its latched sample reaches the new subscriber too
    got_images, got_spec = [], []
    node.create_subscription(Image, '/rr/image', lambda b: got_images.append(bytes(b)),
                             LOSSLESS, raw=True)
    node.create_subscription(String, '/rr/spec', lambda m: got_spec.append(m.data), LATCHED_SUB)
    play = start(procs, 'replay', bag, '--rate', '0')
    spin_until(executor, lambda: len(got_images) >= 40 and got_spec, 20.0, 'replayed messages')
    _, err = play.communicate(timeout=20)
    assert play.returncode == 0, err
    assert got_images == [raw for _, raw, _ in recorded]
    assert got_spec == ['{"kind": "sbhe"}']


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_signal_closes_bag_with_every_message(ros, procs, tmp_path, sig):
    node, executor = ros
    bag = tmp_path / 'bag'
    pub = node.create_publisher(Image, '/rr/sig', LOSSLESS)  # keep-all: no loss at the source
    rec = start(procs, 'record', '-o', bag, '--topics', '/rr/sig')  # default 1 s flushing
    wait_matched(executor, pub, rec)
    publish_images(pub, 300)
    stop_recorder(rec, sig)
    assert (bag / 'metadata.yaml').is_file()
    assert len(bag_messages(bag, '/rr/sig')) == 300


def test_record_stops_by_itself_at_max_messages(ros, procs, tmp_path):
    node, executor = ros
    bag = tmp_path / 'bag'
    pub = node.create_publisher(Image, '/rr/max', LOSSLESS)
    rec = start(procs, 'record', '-o', bag, '--topics', '/rr/max', '--max-messages', '7')
    wait_matched(executor, pub, rec)
    publish_images(pub, 20)
    _, err = rec.communicate(timeout=20)
    assert rec.returncode == 0, err
    assert [m.header.stamp.nanosec for _, _, m in bag_messages(bag, '/rr/max')] == [
        1_000_000 * (i + 1) for i in range(7)]


def test_record_fails_cleanly_when_no_topic_appears(tmp_path):
    res = subprocess.run([sys.executable, '-m', 'tactile_tools.record', '-o', tmp_path / 'b',
                          '--topics', '/rr/nobody', '--discovery-timeout', '1'],
                         capture_output=True, text=True, timeout=30)
    assert res.returncode == 2
    assert 'none of /rr/nobody has a publisher after 1 s' in res.stderr
    assert not (tmp_path / 'b').exists()


def test_sigkill_leaves_recoverable_chunks(ros, procs, tmp_path):
    node, executor = ros
    bag = tmp_path / 'bag'
    pub = node.create_publisher(Image, '/rr/kill', PUBLISHER_QOS)
    rec = start(procs, 'record', '-o', bag, '--topics', '/rr/kill', '--flush-interval', '0')
    wait_matched(executor, pub, rec)
    publish_images(pub, 30)
    # Every message is flushed on arrival: poll until the unfinished file holds all 30.
    mcap_file = bag / 'bag.mcap'
    probes = iter(range(1000))

    def all_on_disk():
        return (mcap_file.exists() and
                recover_bag(bag, tmp_path / f'probe{next(probes)}').get('/rr/kill') == 30)
    spin_until(executor, all_on_disk, 10.0, 'flushed messages')
    rec.kill()
    rec.wait(timeout=10)
    assert not (bag / 'metadata.yaml').exists()
    with pytest.raises(ReaderError):
        Reader(mcap_file).open()  # no footer: plain readers refuse the file

    fixed = tmp_path / 'fixed'
    res = subprocess.run([sys.executable, '-m', 'tactile_tools.record', '--recover', bag,
                          '-o', fixed], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    msgs = bag_messages(fixed, '/rr/kill')
    assert len(msgs) == 30
    assert np.array_equal(msgs[-1][2].data.view('<f4').reshape(8, 8), frame(29))


def test_read_recorded_bag_matches_images_to_labels(ros, procs, tmp_path):
    node, executor = ros
    bag = tmp_path / 'bag'
    img = node.create_publisher(Image, '/rb/image', PUBLISHER_QOS)
    lab = node.create_publisher(Header, '/rb/true_label', PUBLISHER_QOS)
    pose = node.create_publisher(PoseStamped, '/rb/true_pose', PUBLISHER_QOS)
    rec = start(procs, 'record', '-o', bag, '--topics', '/rb/image', '/rb/true_label',
                '/rb/true_pose')
    for pub in (img, lab, pose):
        wait_matched(executor, pub, rec)
    for i in range(6):
        stamp = ns_to_stamp(10_000 * (i + 1))
        img.publish(array_to_image(frame(i, 4), stamp, 'tactile_skin'))
        if i != 5:  # the last image has no label
            lab.publish(label_header(stamp, CLASSES[i % 3]))
        if i % 2 == 0:
            pose.publish(pose_stamped(stamp, 'tactile_skin', 0.001 * i, -0.002, math.radians(30)))
    for pub in (img, lab, pose):
        assert pub.wait_for_all_acked(Duration(seconds=10))
    stop_recorder(rec)

    ds = read_recorded_bag(bag, '/rb/image', '/rb/true_label', '/rb/true_pose',
                           class_names=CLASSES)
    assert ds.labels.tolist() == [0, 1, 2, 0, 1]
    assert ds.raw[4].shape == (5, 4, 4) and ds.raw[4].dtype == np.float32
    assert np.array_equal(ds.raw[4][3], frame(3, 4))
    assert ds.meta['unmatched_images'] == 1 and ds.meta['unmatched_labels'] == 0
    assert ds.perturbation.tolist() == [-1] * 5
    np.testing.assert_allclose(ds.poses[2], [2.0, -2.0, 30.0], atol=1e-9)
    assert np.isnan(ds.poses[1]).all()

    with pytest.raises(InvalidFileError, match=r'bag: no topic /tactile/nothing'):
        read_recorded_bag(bag, '/tactile/nothing', '/rb/true_label', class_names=CLASSES)
    with pytest.raises(InvalidFileError, match=r"unknown class ids \['drill'\]"):
        read_recorded_bag(bag, '/rb/image', '/rb/true_label', class_names=('banana', 'cup'))


def _dataset_style_bag(path, k=12):
    """A bag shaped like io/dataset_bag output, written with rosbags only."""
    Img = TYPESTORE.types['sensor_msgs/msg/Image']
    Hdr = TYPESTORE.types['std_msgs/msg/Header']
    Time = TYPESTORE.types['builtin_interfaces/msg/Time']
    with BagRecorder(path) as bag:
        bag.add_topic('/dataset/r4/image', 'sensor_msgs/msg/Image')
        bag.add_topic('/dataset/label', 'std_msgs/msg/Header')
        bag.add_topic('/dataset/info', 'std_msgs/msg/String')
        for i in range(k):
            t = 100_000_000 * i  # 10 Hz
            hdr = Hdr(stamp=Time(sec=0, nanosec=t), frame_id=CLASSES[i % 3])
            img = Img(header=Hdr(stamp=hdr.stamp, frame_id='tactile_skin'), height=4, width=4,
                      encoding='32FC1', is_bigendian=0, step=16,
                      data=frame(i, 4).view(np.uint8).reshape(-1))
            bag.write('/dataset/r4/image', bytes(TYPESTORE.serialize_cdr(img, Img.__msgtype__)), t)
            bag.write('/dataset/label', bytes(TYPESTORE.serialize_cdr(hdr, Hdr.__msgtype__)), t)


def test_replay_remaps_a_dataset_bag_at_the_recorded_rate(ros, procs, tmp_path):
    node, executor = ros
    bag = tmp_path / 'dataset'
    _dataset_style_bag(bag)
    images, labels = [], []
    node.create_subscription(Image, '/tactile/image', lambda m: images.append(
        (time.monotonic(), np.frombuffer(m.data, '<f4').reshape(4, 4).copy())), LOSSLESS)
    node.create_subscription(Header, '/tactile/true_label', lambda m: labels.append(m.frame_id),
                             LOSSLESS)
    play = start(procs, 'replay', bag, '--rate', '2', '--wait-subscribers', '15',
                 '--topics', '/dataset/r4/image', '/dataset/label',
                 '--remap', '/dataset/r4/image:=/tactile/image',
                 '/dataset/label:=/tactile/true_label')
    spin_until(executor, lambda: len(images) == 12 and len(labels) == 12, 20.0, 'remapped stream')
    _, err = play.communicate(timeout=20)
    assert play.returncode == 0, err
    assert labels == [CLASSES[i % 3] for i in range(12)]
    assert all(np.array_equal(a, frame(i, 4)) for i, (_, a) in enumerate(images))
    span = images[-1][0] - images[0][0]
    assert 0.4 < span < 1.0, f'11 gaps of 0.1 s at rate 2 should take 0.55 s, took {span:.3f} s'


def test_cli_rejects_bad_input(tmp_path):
    def run(module, *args):
        return subprocess.run([sys.executable, '-m', f'tactile_tools.{module}',
                               *map(str, args)], capture_output=True, text=True)
    (tmp_path / 'exists').mkdir()
    for res, needle in [
            (run('record', '-o', tmp_path / 'exists', '--all'), 'already exists'),
            (run('record', '-o', tmp_path / 'x', '--topics', 'rel'), 'must be absolute'),
            (run('record', '-o', tmp_path / 'x'), '--topics TOPIC'),
            (run('replay', tmp_path / 'missing'), 'no such bag'),
            (run('replay', tmp_path / 'exists'), 'not a readable rosbag2 bag'),
            (run('replay', tmp_path / 'exists', '--remap', 'a=b'), '--remap expects'),
            (run('replay', tmp_path / 'exists', '--rate', '-1'), '--rate must be >= 0')]:
        assert res.returncode == 2, res.stderr
        assert needle in res.stderr
        assert 'Traceback' not in res.stderr


@pytest.mark.pure
def test_bag_recorder_validates_and_keeps_qos(tmp_path):
    with BagRecorder(tmp_path / 'b') as bag:
        with pytest.raises(ValueError, match='not a ROS 2 Jazzy type'):
            bag.add_topic('/x', 'nope_msgs/msg/Nope')
        bag.add_topic('/s', 'std_msgs/msg/String', [make_qos('reliable', 'transient_local', 1)])
        with pytest.raises(ValueError, match='was not added'):
            bag.write('/y', b'', 1)
    with pytest.raises(ValueError, match='already exists'):
        BagRecorder(tmp_path / 'b')
    with Reader(tmp_path / 'b') as reader:
        (conn,) = reader.connections
        assert conn.ext.offered_qos_profiles[0].durability.name == 'TRANSIENT_LOCAL'


@pytest.mark.pure
def test_read_recorded_bag_names_the_bag_on_bad_input(tmp_path):
    with pytest.raises(InvalidFileError, match=r'nothing_here: no such bag'):
        read_recorded_bag(tmp_path / 'nothing_here', class_names=CLASSES)
    (tmp_path / 'not_a_bag').mkdir()
    with pytest.raises(InvalidFileError, match=r'not_a_bag: not a readable rosbag2 bag'):
        read_recorded_bag(tmp_path / 'not_a_bag', class_names=CLASSES)
    _dataset_style_bag(tmp_path / 'ds')
    with pytest.raises(InvalidFileError, match=r'ds: no topic /tactile/image'):
        read_recorded_bag(tmp_path / 'ds', class_names=CLASSES)
    ds = read_recorded_bag(tmp_path / 'ds', '/dataset/r4/image', '/dataset/label',
                           class_names=CLASSES)  # a dataset bag reads too (poses unknown)
    assert len(ds) == 12 and np.isnan(ds.poses).all()


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_replay_rate_zero_waits_for_a_stalled_subscriber(ros, procs, tmp_path):
    """A stalled subscriber lets the bounded keep-all histories fill up (Fast DDS then refuses
    the sample after blocking 100 ms); publishing must wait and retry, not fail or drop."""
    node, executor = ros
    bag = tmp_path / 'many'
    n = 12000
    S = TYPESTORE.types['std_msgs/msg/String']
    with BagRecorder(bag) as rec:
        rec.add_topic('/rr/many', 'std_msgs/msg/String')
        for i in range(n):
            rec.write('/rr/many', bytes(TYPESTORE.serialize_cdr(S(data=str(i)), S.__msgtype__)), i)
    got = []

    def slow_consumer(msg):
        if not got:
            time.sleep(3.0)  # the stall under test, not a wait for a condition
        got.append(msg.data)
    node.create_subscription(String, '/rr/many', slow_consumer, LOSSLESS)
    play = start(procs, 'replay', bag, '--rate', '0')
    # replay waits (up to --ack-timeout, 60 s) until this slow subscriber has acknowledged the
    # tail of its keep-all history, and exits 3 if not: wait longer than replay can
    spin_until(executor, lambda: len(got) >= n or play.poll() not in (None, 0), 90.0,
               f'{n} messages')
    _, err = play.communicate(timeout=20)
    assert play.returncode == 0, err
    assert got == [str(i) for i in range(n)]
