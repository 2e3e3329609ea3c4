"""When ``tactile inspect`` has discovered the graph: every participant the host's discovery ports
count is seen and the graph is quiet (no waiting out a 3 s stall that did not happen), a counted
participant not seen yet keeps it waiting (twice the settle period at most), and without a count
the graph must be unchanged for the settle period."""

from __future__ import annotations

import time
from types import SimpleNamespace

import pytest

from tactile_tools.graph_snapshot import wait_settled

pytestmark = pytest.mark.pure


class FakeGraph:
    """A node's view of the graph: participant ``prefix`` shows its node ``name`` with one
    publisher on ``/<name>/out`` from ``appears_s`` after the start."""

    def __init__(self, participants: dict[str, tuple[str, float]]):
        self.participants = participants
        self.t0 = time.monotonic()

    def _visible(self):
        now = time.monotonic() - self.t0
        return {p: name for p, (name, at) in self.participants.items() if now >= at}

    def get_fully_qualified_name(self):
        return '/me'

    def get_topic_names_and_types(self):
        return [(f'/{name}/out', ['std_msgs/msg/String']) for name in self._visible().values()]

    def get_publishers_info_by_topic(self, topic):
        return [SimpleNamespace(node_name=name, node_namespace='/',
                                endpoint_gid=prefix.encode() * 4)
                for prefix, name in self._visible().items() if topic == f'/{name}/out']

    def get_subscriptions_info_by_topic(self, topic):
        return []

    def get_node_names_and_namespaces(self):
        return [(name, '/') for name in self._visible().values()]


def settle(graph, count, **kw):
    t0 = time.monotonic()
    result, settled = wait_settled(graph, time.sleep, participant_count=count, **kw)
    return result, settled, time.monotonic() - t0


def test_complete_once_every_counted_participant_is_seen_and_the_graph_is_quiet():
    graph = FakeGraph({'aaa': ('me', 0.0), 'bbb': ('cam', 0.0), 'ccc': ('late', 0.4)})
    result, settled, took = settle(graph, lambda: 3, settle_s=30.0, deadline_s=60.0)
    assert settled and result.nodes == ('/cam', '/late')
    assert took < 10.0, f'waited {took:.1f} s: the settle period, not the participant count'


def test_a_counted_participant_not_seen_yet_keeps_it_waiting():
    graph = FakeGraph({'aaa': ('me', 0.0), 'bbb': ('cam', 0.0), 'ccc': ('late', 0.6)})
    result, settled, _ = settle(graph, lambda: 3, settle_s=30.0, deadline_s=60.0, quiet_s=0.1)
    assert settled and '/late' in result.nodes          # not the graph as of 0.1 s
    graph = FakeGraph({'aaa': ('me', 0.0), 'bbb': ('cam', 0.0)})     # the third never shows
    result, settled, took = settle(graph, lambda: 3, settle_s=1.0, deadline_s=60.0)
    assert settled and took >= 2.0 and result.nodes == ('/cam',)   # twice the settle period


def test_a_stalled_discovery_does_not_pass_for_an_empty_graph():
    # the other participants' endpoints arrive after a stall longer than the settle period
    graph = FakeGraph({'aaa': ('me', 0.0), 'bbb': ('cam', 1.5)})
    result, settled, _ = settle(graph, lambda: 2, settle_s=1.0, deadline_s=60.0)
    assert settled and result.nodes == ('/cam',)


@pytest.mark.parametrize('count', [None, lambda: None, lambda: 0])
def test_without_a_count_the_graph_must_be_unchanged_for_the_settle_period(count):
    graph = FakeGraph({'aaa': ('me', 0.0), 'bbb': ('cam', 0.0)})
    result, settled, took = settle(graph, count, settle_s=1.0, deadline_s=60.0)
    assert settled and took >= 1.0 and result.nodes == ('/cam',)
