"""What the ROS graph looks like from one node: topics with their endpoints, nodes, QoS text.

:func:`snapshot` reads the graph once; :func:`wait_settled` polls it until it has not changed for
a settle period and is self-consistent, or a deadline passes. Discovery reaches a new participant
either at once or after a stall of about 3 s (Fast DDS resends participant announcements every
few seconds; /work/shared/reference measurements), so the default settle period is longer than
that stall: a listing made after it contains every participant that was up when it started.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

#: Topics every rclpy node makes; hidden from listings unless --all.
OWN_TOPICS = ('/rosout', '/parameter_events')
#: Default settle period, seconds (longer than the ~3 s discovery stall).
DEFAULT_SETTLE_S = 3.5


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

    def topic(self, name: str) -> TopicInfo | None:
        return next((t for t in self.topics if t.name == name), None)


def snapshot(node, exclude_self: bool = True) -> Graph:
    """The graph as ``node`` sees it now. ``exclude_self`` leaves out ``node``'s own endpoints."""
    me = node.get_fully_qualified_name()
    topics = []
    named = set()
    for name, types in sorted(node.get_topic_names_and_types()):
        pubs = sorted(_fqn(i.node_namespace, i.node_name)
                      for i in node.get_publishers_info_by_topic(name))
        subs = sorted(_fqn(i.node_namespace, i.node_name)
                      for i in node.get_subscriptions_info_by_topic(name))
        if exclude_self:
            pubs = [p for p in pubs if p != me]
            subs = [s for s in subs if s != me]
        if not pubs and not subs:
            continue
        named.update(pubs)
        named.update(subs)
        topics.append(TopicInfo(name, tuple(types), tuple(pubs), tuple(subs)))
    nodes = sorted({_fqn(ns, n) for n, ns in node.get_node_names_and_namespaces()} - {me}
                   if exclude_self else {_fqn(ns, n) for n, ns in node.get_node_names_and_namespaces()})
    problems = []
    # Endpoints and node names arrive through different discovery messages: an endpoint whose
    # node is not listed yet means discovery is mid-way. (A listed node without endpoints is not
    # an error: tools may have none; the settle period covers endpoints still to come.)
    problems = [f'endpoint of {n} seen, node not yet' for n in sorted(named - set(nodes))]
    return Graph(tuple(topics), tuple(nodes), tuple(problems))


def wait_settled(node, spin_once, *, settle_s: float = DEFAULT_SETTLE_S, deadline_s: float = 10.0,
                 min_nodes: int = 0) -> tuple[Graph, bool]:
    """Poll :func:`snapshot` until it is unchanged for ``settle_s``, consistent, and has at least
    ``min_nodes`` other nodes; give up after ``deadline_s``. Returns ``(graph, settled)``."""
    start = time.monotonic()
    graph = snapshot(node)
    changed_at = start
    while True:
        spin_once(0.05)
        now = time.monotonic()
        new = snapshot(node)
        if new != graph:
            graph, changed_at = new, now
        if (now - changed_at >= settle_s and not new.problems
                and len(new.nodes) >= min_nodes):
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
        parts.append(f'{name}=' + ('infinite' if ns <= 0 or ns >= 0x7FFFFFFFFFFFFFFF else f'{ns / 1e9:g}s'))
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
