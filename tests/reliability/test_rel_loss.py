"""Every loss is counted.

A subscriber that cannot keep up loses messages in its own KEEP_LAST queue; the middleware's
``message_lost`` event does not fire for that (measured here: Fast DDS counts nothing). Every
subscription made through ``Topic.subscription`` therefore also counts the gaps in the
publisher's sequence numbers: the lost count must equal the messages that never arrived, on both
executors, on the node counter and on /diagnostics.
"""

from __future__ import annotations

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Header, String

from tactile_common.ros import topics
from tactile_common.ros.conversions import array_to_image, ns_to_stamp
from tactile_common.ros.diagnostics import DiagnosticsPublisher, DropCounter
from tactile_common.ros.qos import PUBLISHER_QOS
from tactile_cs.core.sbhe import make_operator
from tactile_cs.nodes.recovery_node import RecoveryNode

from helpers.graph import DiagnosticsProbe, RosGraph

pytestmark = pytest.mark.ros

SHALLOW = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5,
                     reliability=ReliabilityPolicy.BEST_EFFORT)


@pytest.fixture(params=['single', 'events'])
def graph(request):
    g = RosGraph(request.param)
    yield g
    g.close()


class Listener(Node):
    """A subscriber with a 5-deep best-effort queue, counted like every node's input."""

    def __init__(self, context):
        super().__init__('slow_listener', context=context)
        self.counter = DropCounter()
        self.got = []
        self.sub = topics.LABEL.subscription(self, lambda m: self.got.append(int(m.frame_id)),
                                             SHALLOW)
        self.diag = DiagnosticsPublisher(self, self.counter)


def test_overflowing_queue_counts_exactly_the_frames_that_never_arrived(graph):
    listener = graph.add(Listener(graph.ctx))
    talker = graph.add(Node('talker', context=graph.ctx))
    pub = talker.create_publisher(Header, 'tactile/label', PUBLISHER_QOS)
    probe = DiagnosticsProbe(talker)
    graph.spin_until(lambda: pub.get_subscription_count() >= 1, 10.0, 'matching')
    pub.publish(Header(frame_id='0'))       # first message: the loss baseline
    graph.spin_until(lambda: listener.got, 10.0, 'the first message')
    n = 400
    for i in range(1, n):                   # a burst while nobody spins: the queue overflows
        pub.publish(Header(frame_id=str(i)))
    graph.spin_until(lambda: listener.got[-1] == n - 1, 10.0, 'the last message')
    graph.spin_for(0.2)
    monitor = listener.sub.monitor
    never_arrived = n - len(set(listener.got))
    assert never_arrived > 0, 'the test needs a subscriber that cannot keep up'
    assert monitor.lost == never_arrived
    assert monitor.received == len(listener.got)
    # Fast DDS: the message_lost event is not registered (it can deadlock the node,
    # middleware.fastdds.qos_events_allowed); with it, it reported 0 for this (docs/reliability.md)
    assert monitor.lost_event is None
    assert listener.counter.snapshot()['lost./tactile/label'] == never_arrived
    graph.spin_until(lambda: probe.values('/slow_listener').get('lost') == str(never_arrived),
                     5.0, '/diagnostics with the lost count')
    first = next(s for s in probe.statuses if s.name.startswith('/slow_listener')
                 and any(kv.key == 'lost' and kv.value == str(never_arrived) for kv in s.values))
    assert first.level == DiagnosticStatus.WARN and f'lost {never_arrived} message' in first.message


def test_recovery_that_cannot_keep_up_reports_lost_measurements(graph):
    """The real slow node: recovery (FISTA per frame, queue_depth 5) under a burst of
    measurements of the compressor's Phi."""
    op = make_operator('sbhe', n=4096, m=64, block_size=32, seed=0)
    rec = graph.add(RecoveryNode(context=graph.ctx,
                                 parameter_overrides=[Parameter('max_iter', value=200)]))
    src = graph.add(Node('measurement_source', context=graph.ctx))  # the only publisher
    pub = topics.MEASUREMENTS.publisher(src)
    topics.MEASUREMENT_SPEC.publisher(src).publish(String(data=op.spec.to_json()))
    probe = DiagnosticsProbe(src)
    fingerprint = op.spec.fingerprint
    graph.spin_until(lambda: rec.fingerprint == fingerprint
                     and pub.get_subscription_count() >= 1, 10.0, 'matching')
    frame = np.random.default_rng(0).uniform(0, 0.01, 64 * 64)
    y = op.apply(frame).reshape(1, -1)
    pub.publish(array_to_image(y, ns_to_stamp(1), fingerprint))
    graph.spin_until(lambda: rec.counter.published >= 1, 20.0, 'the first recovered frame')
    n = 60
    for k in range(2, n + 1):
        pub.publish(array_to_image(y, ns_to_stamp(k), fingerprint))
    monitor = rec.counter.inputs['/tactile/measurements']
    graph.spin_until(lambda: monitor.received + monitor.lost == n, 60.0,
                     'recovery to account for every measurement')
    assert monitor.lost > 0 and rec.counter.received == monitor.received == rec.counter.published
    graph.spin_until(lambda: probe.values('/recovery_node').get('lost./tactile/measurements')
                     == str(monitor.lost), 10.0, "recovery's /diagnostics")


def test_sequence_gaps_are_not_counted_while_a_topic_has_two_publishers(graph):
    listener = graph.add(Listener(graph.ctx))
    a = graph.add(Node('talker_a', context=graph.ctx))
    b = graph.add(Node('talker_b', context=graph.ctx))
    pa = a.create_publisher(Header, 'tactile/label', PUBLISHER_QOS)
    pb = b.create_publisher(Header, 'tactile/label', PUBLISHER_QOS)
    graph.spin_until(lambda: pa.get_subscription_count() and pb.get_subscription_count()
                     and listener.count_publishers('/tactile/label') == 2, 10.0, 'matching')
    for i in range(20):  # interleaved numbers from two writers look like gaps
        (pa if i % 3 else pb).publish(Header(frame_id=str(i)))
        graph.spin_for(0.01)
    graph.spin_until(lambda: len(listener.got) == 20, 10.0, 'all 20 messages')
    assert listener.sub.monitor.lost == 0
