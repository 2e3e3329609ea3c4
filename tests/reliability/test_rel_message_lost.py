"""A lossy stream must not wedge a node: the middleware's ``message_lost`` event is not
registered on Fast DDS, where it deadlocks the subscribing process (ros2/rmw_fastrtps#890, after
the pinned 8.4.3; docs/reliability.md): the setting that decides it, the subscriptions it gives,
and contract subscribers under a lossy flood (benchmarks/message_lost_deadlock.py) that keep
running, count their loss from the publishers' sequence numbers and stop on SIGINT.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from rclpy.event_handler import QoSSubscriptionEventType
from rclpy.node import Node

from tactile_common.ros import topics
from tactile_common.ros.diagnostics import DropCounter
from tactile_common.ros.middleware import fastdds

from helpers.graph import RosGraph

pytestmark = pytest.mark.pure

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / 'benchmarks'))
import message_lost_deadlock  # noqa: E402


@pytest.mark.parametrize('value, rmw, expected', [
    ('', 'rmw_fastrtps_cpp', False), ('auto', 'rmw_fastrtps_dynamic_cpp', False),
    ('auto', 'rmw_cyclonedds_cpp', True), ('on', 'rmw_fastrtps_cpp', True),
    ('OFF', 'rmw_cyclonedds_cpp', False), ('1', 'rmw_fastrtps_cpp', True)])
def test_the_event_is_registered_only_where_it_cannot_deadlock(monkeypatch, value, rmw, expected):
    monkeypatch.setenv(fastdds.QOS_EVENTS_ENV, value)
    assert fastdds.qos_events_allowed(rmw) is expected


def test_a_wrong_setting_is_refused_with_its_name(monkeypatch):
    monkeypatch.setenv(fastdds.QOS_EVENTS_ENV, 'maybe')
    with pytest.raises(ValueError, match='TACTILE_MESSAGE_LOST_EVENTS must be auto, on or off'):
        fastdds.qos_events_allowed('rmw_fastrtps_cpp')


def message_lost_handlers(sub):
    return [h for h in sub.event_handlers
            if h.event_type == QoSSubscriptionEventType.RCL_SUBSCRIPTION_MESSAGE_LOST]


@pytest.mark.ros
@pytest.mark.parametrize('setting', ['auto', 'on'])
def test_subscriptions_follow_the_setting(monkeypatch, setting):
    monkeypatch.setenv(fastdds.QOS_EVENTS_ENV, setting)
    g = RosGraph('events')
    try:
        node = g.add(Node('lost_event_probe', context=g.ctx))
        node.counter = DropCounter()
        sub = topics.IMAGE.subscription(node, lambda msg: None)
        snapshot = node.counter.snapshot()
        pub = topics.IMAGE.publisher(node)
        if setting == 'auto':       # these wheels: Fast DDS: no QoS event handler at all
            assert sub.event_handlers == [] and pub.event_handlers == []
            assert sub.monitor.lost_event is None and 'lost_event./tactile/image' not in snapshot
        else:
            assert len(message_lost_handlers(sub)) == 1
            assert sub.monitor.lost_event == 0 and snapshot['lost_event./tactile/image'] == 0
        assert snapshot['lost./tactile/image'] == 0
    finally:
        g.close()


@pytest.mark.processes
@pytest.mark.slow
def test_contract_subscribers_under_a_lossy_flood_keep_running_and_stop_on_sigint():
    pub = message_lost_deadlock.start_publisher()
    try:
        # two subscribers for 15 s (registering the event, the contract's subscriptions wedged
        # 6 of 6 such runs; that none is registered is checked above, without processes)
        results = message_lost_deadlock.run_trial('project', concurrent=2, seconds=15.0)
    finally:
        message_lost_deadlock.stop_publisher(pub)
    wedged = [(r['wedged'], r['last_line'], r['stack']) for r in results if r['wedged']]
    assert not wedged, wedged
    assert all(r['returncode'] == 0 for r in results), results
    # the flood is lossy (else the test shows nothing) and the loss is counted
    lost = [int(r['last_line'].rpartition('lost=')[2]) for r in results]
    assert all(n > 0 for n in lost), results
