"""Replay never loses silently: with ``reliable_input`` the compressor and the classifier are
reliable keep-all subscribers and every frame of ``replay --rate 0`` gives one measurement and one
label (here 1,200 frames; the full 5,760-frame dataset: benchmarks/bench_replay_loss.py); without
it replay prints what each best-effort subscriber received and lost; an acknowledgement wait that
times out exits 3.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image
from std_msgs.msg import Header

from tactile_classify.nodes.classifier_node import ClassifierNode
from tactile_cs.nodes.compressor_node import CompressorNode
from tactile_sim.core.dataset import generate_dataset
from tactile_sim.core.objects import CLASS_NAMES
from tactile_sim.io.dataset_bag import write_dataset_bag
from tactile_tools.io.bag_record import BagRecorder

from helpers.graph import RosGraph
from helpers.models import tiny_model
from helpers.processes import BIN, read_until

pytestmark = pytest.mark.processes

FRAMES = 1200   # 4 objects x 300 perturbations


@pytest.fixture(scope='module')
def dataset_bag(tmp_path_factory):
    ds = generate_dataset(CLASS_NAMES[:4], resolutions=(64,), perturbations=np.arange(300), seed=3,
                          progress=False)
    assert len(ds) == FRAMES
    return write_dataset_bag(ds, tmp_path_factory.mktemp('replay') / 'ds')


@pytest.fixture(scope='module')
def model(tmp_path_factory):
    return tiny_model(tmp_path_factory.mktemp('replay_model') / 'model')


@pytest.fixture
def graph():
    g = RosGraph('events')
    yield g
    g.close()


def replay(*args):
    return subprocess.Popen([str(BIN / 'tactile'), 'replay', *map(str, args)],
                            stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=dict(os.environ))


IMAGES = ('--topics', '/dataset/r64/image', '--remap', '/dataset/r64/image:=/tactile/image')


@pytest.mark.timeout(300)
def test_lossless_replay_gives_every_measurement_and_label(graph, dataset_bag, model):
    reliable = [Parameter('reliable_input', value=True)]
    comp = graph.add(CompressorNode(context=graph.ctx, parameter_overrides=reliable))
    clf = graph.add(ClassifierNode(context=graph.ctx, parameter_overrides=reliable + [
        Parameter('model_path', value=model)]))
    graph.spin_until(lambda: clf.spec_state == 'matched' and clf._sub is not None
                     and comp._meas_pub.get_subscription_count() >= 1, 20.0, 'the classifier')
    play = replay(dataset_bag, '--rate', '0', *IMAGES)
    graph.spin_until(lambda: play.poll() is not None and clf.counter.published >= FRAMES
                     or play.poll() not in (None, 0), 120.0, 'replay and every label')
    _, err = play.communicate(timeout=30)
    assert play.returncode == 0, err
    assert f'published {FRAMES} messages' in err
    graph.spin_for(0.5)
    assert comp.counter.received == comp.counter.published == FRAMES   # measurements
    assert clf.counter.received == clf.counter.published == FRAMES     # labels
    assert comp.counter.total_lost == clf.counter.total_lost == 0


@pytest.mark.timeout(300)
def test_replay_reports_what_a_best_effort_subscriber_received(graph, dataset_bag):
    """... and exits 4 if it lost any (``--allow-loss``: only a warning, exit 0)."""
    # default: best effort, depth 1000; in its own namespace so that no other subscriber on the
    # domain enters the report
    comp = graph.add(CompressorNode(context=graph.ctx, namespace='/loss_report'))
    src = graph.add(Node('probe', context=graph.ctx))
    graph.spin_until(lambda: src.count_subscribers('/loss_report/tactile/image') >= 1, 10.0,
                     'the compressor')
    monitor = comp.counter.inputs['/loss_report/tactile/image']
    for allow in ((), ('--allow-loss',)):
        graph.spin_for(1.5)   # its next /diagnostics report: replay's baseline
        before = monitor.received
        play = replay(dataset_bag, '--rate', '0', '--topics', '/dataset/r64/image',
                      '--remap', '/dataset/r64/image:=/loss_report/tactile/image', *allow)
        graph.spin_until(lambda p=play: p.poll() is not None, 120.0, 'replay')
        _, err = play.communicate(timeout=30)
        got = monitor.received - before
        lost = FRAMES - got
        expected = (f'/loss_report/tactile/image: best-effort subscriber '
                    f'/loss_report/compressor_node received {got} of {FRAMES}'
                    + (f', LOST {lost}' if lost else ', lost none'))
        assert expected in err, err
        assert play.returncode == (4 if lost and not allow else 0), err
        if lost:
            assert 'reliable_input:=true' in err
            assert monitor.lost <= FRAMES   # the tail is invisible to it
            assert ('--allow-loss' in err) == (not allow), err


class HalfLabeller(Node):
    """A stand-in classifier: labels every second image it gets (reliable, keep-all)."""

    def __init__(self, context, namespace):
        super().__init__('half_labeller', namespace=namespace, context=context)
        self.pub = self.create_publisher(Header, 'tactile/label', QoSProfile(
            history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE))
        self.seen = 0
        self.create_subscription(Image, 'tactile/image', self._on_image, QoSProfile(
            history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE))

    def _on_image(self, msg):
        self.seen += 1
        if self.seen % 2:
            self.pub.publish(Header(stamp=msg.header.stamp, frame_id='banana'))


@pytest.mark.timeout(300)
def test_replay_counts_the_labels_that_reach_the_end(graph, dataset_bag, model):
    """Lossless chain: a label for every frame, exit 0. A chain that labels half: says so and
    exits 4 (``--allow-loss``: 0)."""
    reliable = [Parameter('reliable_input', value=True)]
    comp = graph.add(CompressorNode(context=graph.ctx, namespace='/e2e',
                                    parameter_overrides=reliable))
    clf = graph.add(ClassifierNode(context=graph.ctx, namespace='/e2e', parameter_overrides=(
        reliable + [Parameter('model_path', value=model)])))
    half = graph.add(HalfLabeller(graph.ctx, '/e2e_half'))
    graph.spin_until(lambda: clf.spec_state == 'matched' and clf._sub is not None
                     and comp._meas_pub.get_subscription_count() >= 1, 20.0, 'the classifier')
    runs = {}
    for ns, allow in (('/e2e', ()), ('/e2e_half', ()), ('/e2e_half', ('--allow-loss',))):
        play = replay(dataset_bag, '--rate', '0', '--topics', '/dataset/r64/image',
                      '--remap', f'/dataset/r64/image:={ns}/tactile/image', *allow)
        graph.spin_until(lambda p=play: p.poll() is not None, 180.0, 'replay')
        runs[ns, allow] = (play.returncode, play.communicate(timeout=30)[1])
    code, err = runs['/e2e', ()]
    assert code == 0, err
    assert (f'end to end: /e2e/tactile/label has a label for {FRAMES} of the {FRAMES} frames '
            'published on /e2e/tactile/image') in err, err
    assert clf.counter.published == FRAMES and half.seen == 2 * FRAMES
    for allow in ((), ('--allow-loss',)):
        code, err = runs['/e2e_half', allow]
        assert (f'end to end: /e2e_half/tactile/label has a label for {FRAMES // 2} of the '
                f'{FRAMES} frames published on /e2e_half/tactile/image, '
                f'{FRAMES // 2} without one') in err, err
        assert code == (0 if allow else 4), err


STALLED_SUBSCRIBER = '''
import rclpy, sys
from rclpy.qos import QoSProfile, HistoryPolicy, ReliabilityPolicy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node('stalled_subscriber')
node.create_subscription(String, '/stall/chatter', lambda m: print('got', m.data, flush=True),
                         QoSProfile(history=HistoryPolicy.KEEP_ALL,
                                    reliability=ReliabilityPolicy.RELIABLE))
print('ready', flush=True)
rclpy.spin(node)
'''


def test_replay_exits_3_when_reliable_subscribers_do_not_acknowledge(tmp_path):
    from rosbags.typesys import Stores, get_typestore
    types = get_typestore(Stores.ROS2_JAZZY)
    S = types.types['std_msgs/msg/String']
    bag = tmp_path / 'chatter'
    with BagRecorder(bag) as rec:
        rec.add_topic('/stall/chatter', 'std_msgs/msg/String')
        for i in range(20):   # the first at 0 s, the others 2 s later
            t_ns = 0 if i == 0 else 2_000_000_000 + i * 1_000_000
            rec.write('/stall/chatter', bytes(types.serialize_cdr(S(data=str(i)), S.__msgtype__)),
                      t_ns)
    sub = subprocess.Popen([sys.executable, '-c', STALLED_SUBSCRIBER], stdout=subprocess.PIPE,
                           text=True, env=dict(os.environ))
    try:
        read_until(sub, 'ready')
        play = replay(bag, '--rate', '1', '--wait-subscribers', '20', '--ack-timeout', '2')
        read_until(sub, 'got 0')
        sub.send_signal(signal.SIGSTOP)   # still in the graph, but acknowledges nothing more
        _, err = play.communicate(timeout=60)
        assert play.returncode == 3, err
        assert 'did not acknowledge every message within --ack-timeout 2 s' in err
        assert '/stall/chatter' in err
    finally:
        sub.send_signal(signal.SIGCONT)
        sub.kill()
        sub.wait(timeout=10)


@pytest.mark.pure
def test_loss_report_waits_until_rmw_names_each_subscriber():
    """rmw can discover a subscription before the node that owns it and name it
    '_NODE_NAME_UNKNOWN_' meanwhile: the report waits (up to a deadline) for the real name, which
    it needs to match the subscriber's /diagnostics."""
    from types import SimpleNamespace

    from rclpy.qos import ReliabilityPolicy

    from tactile_tools.replay import UNKNOWN_NODE_NAME, best_effort_subscribers

    class GraphNamingLate:
        def __init__(self, unknown_calls):
            self.calls, self.unknown_calls = 0, unknown_calls

        def get_subscriptions_info_by_topic(self, topic):
            self.calls += 1
            known = self.calls > self.unknown_calls
            return [SimpleNamespace(node_name='compressor_node' if known else UNKNOWN_NODE_NAME,
                                    node_namespace='/' if known else '_NODE_NAMESPACE_UNKNOWN_',
                                    qos_profile=SimpleNamespace(reliability=ReliabilityPolicy.BEST_EFFORT))]

    assert best_effort_subscribers(GraphNamingLate(3), '/tactile/image', resolve_timeout_s=5.0) == \
        ['/compressor_node']
    assert best_effort_subscribers(GraphNamingLate(3), '/tactile/image') == \
        [f'_NODE_NAMESPACE_UNKNOWN_/{UNKNOWN_NODE_NAME}']            # no wait: the first answer
    late = GraphNamingLate(10**9)
    t0 = time.monotonic()
    assert best_effort_subscribers(late, '/tactile/image', resolve_timeout_s=0.3)[0].endswith(
        UNKNOWN_NODE_NAME)                                            # gives up at the deadline
    assert 0.3 <= time.monotonic() - t0 < 2.0
