"""What the ROS graph looks like from one node: topics with their endpoints, nodes, QoS text.

:func:`snapshot` reads the graph once; :func:`wait_settled` polls it until discovery is complete
and the graph self-consistent, or a deadline passes. Discovery reaches a new participant either at
once or after a stall until the other's next periodic announcement (every 3 s by Fast DDS's
default, 0.25 s with the stack's profile), so "unchanged for a while" alone would have to wait
longer than the longest stall every time. When
discovery is local to this host (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, the stack's
default, on Fast DDS), the kernel's table of bound discovery ports says how many participants
run in the domain (:func:`tactile_common.ros.middleware.fastdds.local_participants`): once that
many are seen (by the GUID prefixes of their endpoints) and the graph has been quiet for
:data:`QUIET_S`, it is complete; a participant still to be discovered keeps the wait going. Else
(discovery beyond this host, no count) the graph must be unchanged for the settle period.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field

#: Topics every rclpy node makes; hidden from listings unless --all.
OWN_TOPICS = ('/rosout', '/parameter_events')
#: Default settle period, seconds (longer than the ~3 s discovery stall): without a participant
#: count, the graph must be unchanged this long.
DEFAULT_SETTLE_S = 3.5
#: With every local participant seen, the graph must be unchanged this long: a participant's
#: endpoints can arrive in two bursts about 0.33 s apart (seen in 2 of 12 listings here)
QUIET_S = 0.5


def _fqn(namespace: str, name: str) -> str:
    return (namespace.rstrip('/') + '/' + name) if namespace else '/' + name


@dataclass(frozen=True)
class TopicInfo:
    name: str
    types: tuple[str, ...]
    publishers: tuple[str, ...]     # fully qualified node names, sorted (one per endpoint)
    subscribers: tuple[str, ...]


@dataclass(frozen=True)
class Graph:
    topics: tuple[TopicInfo, ...]
    nodes: tuple[str, ...]          # fully qualified, sorted
    problems: tuple[str, ...] = field(default=(), compare=False)
    #: GUID prefixes of the participants with an endpoint in the graph (``node``'s own too)
    participants: frozenset = field(default=frozenset(), compare=False)

    def topic(self, name: str) -> TopicInfo | None:
        return next((t for t in self.topics if t.name == name), None)


def snapshot(node, exclude_self: bool = True) -> Graph:
    """The graph as ``node`` sees it now. ``exclude_self`` leaves out ``node``'s own endpoints."""
    from tactile_common.ros.middleware.fastdds import participant_of

    me = node.get_fully_qualified_name()
    topics = []
    named = set()
    participants = set()
    for name, types in sorted(node.get_topic_names_and_types()):
        pub_infos = node.get_publishers_info_by_topic(name)
        sub_infos = node.get_subscriptions_info_by_topic(name)
        participants.update(participant_of(i.endpoint_gid) for i in [*pub_infos, *sub_infos])
        pubs = sorted(_fqn(i.node_namespace, i.node_name) for i in pub_infos)
        subs = sorted(_fqn(i.node_namespace, i.node_name) for i in sub_infos)
        if exclude_self:
            pubs = [p for p in pubs if p != me]
            subs = [s for s in subs if s != me]
        if not pubs and not subs:
            continue
        named.update(pubs)
        named.update(subs)
        topics.append(TopicInfo(name, tuple(types), tuple(pubs), tuple(subs)))
    nodes = sorted({_fqn(ns, n) for n, ns in node.get_node_names_and_namespaces()} - {me}
                   if exclude_self else {_fqn(ns, n)
                                         for n, ns in node.get_node_names_and_namespaces()})
    problems = []
    # Endpoints and node names arrive through different discovery messages: an endpoint whose
    # node is not listed yet means discovery is mid-way. (A listed node without endpoints is not
    # an error: tools may have none; the settle period covers endpoints still to come.)
    problems = [f'endpoint of {n} seen, node not yet' for n in sorted(named - set(nodes))]
    return Graph(tuple(topics), tuple(nodes), tuple(problems), frozenset(participants))


def local_participant_count(node) -> Callable[[], int | None] | None:
    """A ``() -> count`` of the participants of ``node``'s domain on this host, when that count
    is all there is to discover: Fast DDS with discovery on this host only (LOCALHOST or OFF,
    no static peers). None otherwise."""
    import rclpy

    from tactile_common.ros.middleware.fastdds import local_participants

    scope = os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '').strip().upper()
    if (scope not in ('LOCALHOST', 'OFF') or os.environ.get('ROS_STATIC_PEERS', '').strip()
            or not rclpy.get_rmw_implementation_identifier().startswith('rmw_fastrtps')):
        return None
    domain = node.context.get_domain_id()
    return lambda: local_participants(domain)


def wait_settled(node, spin_once, *, settle_s: float = DEFAULT_SETTLE_S, deadline_s: float = 10.0,
                 min_nodes: int = 0, quiet_s: float = QUIET_S,
                 participant_count: Callable[[], int | None] | None | str = 'auto',
                 ) -> tuple[Graph, bool]:
    """Poll :func:`snapshot` until discovery is complete, the graph consistent and with at least
    ``min_nodes`` other nodes; give up after ``deadline_s``. Returns ``(graph, settled)``.

    Complete: at least ``participant_count()`` participants seen (this node's included) and the
    graph unchanged for ``quiet_s``; or, without a count (``participant_count`` None or giving
    None or 0; ``'auto'``: :func:`local_participant_count`), unchanged for ``settle_s``; or, with
    a count not met, unchanged for ``2 * settle_s``.
    """
    if participant_count == 'auto':
        participant_count = local_participant_count(node)
    start = time.monotonic()
    graph = snapshot(node)
    changed_at = start
    while True:
        spin_once(0.02)
        now = time.monotonic()
        new = snapshot(node)
        if new != graph or new.participants != graph.participants:
            graph, changed_at = new, now
        quiet = now - changed_at
        if not new.problems and len(new.nodes) >= min_nodes:
            expected = None
            if quiet >= quiet_s and participant_count is not None:
                expected = participant_count()
                # 0: not even this process's participant is counted: the count is blind here
                if expected and len(new.participants) >= expected:
                    return new, True
            # no count: the settle period decides; a count not met (a participant without
            # endpoints, or discovery stalled, which takes ~3 s at times) needs twice as long
            if quiet >= (2 * settle_s if expected else settle_s):
                return new, True
        if now - start >= deadline_s:
            return new, False


def _enum(value) -> str:
    name = getattr(value, 'name', str(value))
    return name.upper()


def qos_text(profile) -> str:
    """``RELIABLE TRANSIENT_LOCAL KEEP_LAST(1) ...`` for an endpoint's QoS profile."""
    history = _enum(profile.history)
    depth = f'({profile.depth})' if history == 'KEEP_LAST' else ''
    parts = [f'reliability={_enum(profile.reliability)}', f'durability={_enum(profile.durability)}',
             f'history={history}{depth}', f'liveliness={_enum(profile.liveliness)}']
    for name in ('deadline', 'lifespan'):
        d = getattr(profile, name)
        ns = d.nanoseconds if hasattr(d, 'nanoseconds') else 0
        parts.append(f'{name}=' + ('infinite' if ns <= 0 or ns >= 0x7FFFFFFFFFFFFFFF
                                   else f'{ns / 1e9:g}s'))
    return ' '.join(parts)


def format_graph(graph: Graph, show_all: bool = False) -> list[str]:
    """``tactile inspect list`` lines: topics with publishers and subscribers, then nodes."""
    lines = ['topics:']
    shown = [t for t in graph.topics if show_all or t.name not in OWN_TOPICS]
    for t in shown:
        lines.append(f'  {t.name}  {",".join(t.types)}  publishers={len(t.publishers)} '
                     f'subscribers={len(t.subscribers)}')
        lines.append('    publishers:  ' + (', '.join(t.publishers) or '-'))
        lines.append('    subscribers: ' + (', '.join(t.subscribers) or '-'))
    if not shown:
        lines.append('  (none)')
    lines.append('nodes:')
    lines.extend(f'  {n}' for n in graph.nodes)
    if not graph.nodes:
        lines.append('  (none)')
    return lines
