"""Per-node message counters and their ``/diagnostics`` report.

Every node counts what it received, what it published and what it dropped, per reason (the
``reason`` code of :class:`tactile_common.ros.conversions.MessageError`, or a node-specific one such
as ``'foreign_spec'``). :class:`DiagnosticsPublisher` publishes the counts as one
``diagnostic_msgs/DiagnosticStatus`` (key/value pairs) at 1 Hz, the way ``diagnostic_updater``
does for C++ drivers, so ``ros2 topic echo /diagnostics`` (or rqt_runtime_monitor) shows them.
"""

from __future__ import annotations

from collections import Counter
from typing import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from tactile_common.ros.qos import PUBLISHER_QOS

DIAGNOSTICS_TOPIC = '/diagnostics'  # absolute: one aggregator for every namespace
OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


class DropCounter:
    """Counts received / published messages and drops per reason (plain integers, ~0.1 us each)."""

    def __init__(self):
        self.received = 0
        self.published = 0
        self.dropped: Counter = Counter()

    def drop(self, reason: str, n: int = 1) -> int:
        """Count ``n`` dropped messages under ``reason``; return that reason's total so far."""
        self.dropped[reason] += n
        return self.dropped[reason]

    @property
    def total_dropped(self) -> int:
        return sum(self.dropped.values())

    def summary(self) -> str:
        """``'shape: 2, non_finite: 1'`` (empty string when nothing was dropped)."""
        return ', '.join(f'{k}: {v}' for k, v in sorted(self.dropped.items()))

    def snapshot(self) -> dict[str, int]:
        """All counts as a flat dict: ``received``, ``published``, ``dropped``, ``dropped.<reason>``."""
        out = {'received': self.received, 'published': self.published,
               'dropped': self.total_dropped}
        out.update({f'dropped.{k}': v for k, v in sorted(self.dropped.items())})
        return out


def warn_drop(logger, counter: DropCounter, topic: str, exc: Exception) -> None:
    """Count a message of ``topic`` dropped because of ``exc`` under its ``reason`` code
    (``MessageError.reason``, else ``'invalid'``) and warn, at most every 5 s per node."""
    reason = getattr(exc, 'reason', 'invalid')
    count = counter.drop(reason)
    logger.warning(f'dropped {topic}: {exc} ({count} dropped for {reason})',
                   throttle_duration_sec=5.0)


def diagnostic_status(name: str, counter: DropCounter, *, hardware_id: str = '',
                      level: int | None = None, message: str | None = None,
                      extra: dict | None = None, new_drops: int = 0) -> DiagnosticStatus:
    """Build the ``DiagnosticStatus`` for one node: counts as ``KeyValue`` strings.

    Without an explicit ``level``/``message`` the level is WARN when ``new_drops`` (drops since
    the previous report) is positive and OK otherwise.
    """
    if level is None:
        level = WARN if new_drops > 0 else OK
    if message is None:
        message = (f'dropped {new_drops} message(s) since last report ({counter.summary()})'
                   if new_drops > 0 else 'ok')
    values = [KeyValue(key=k, value=str(v)) for k, v in counter.snapshot().items()]
    for k, v in (extra or {}).items():
        values.append(KeyValue(key=str(k), value=str(v)))
    return DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id,
                            values=values)


class DiagnosticsPublisher:
    """Publishes a node's :class:`DropCounter` on ``/diagnostics`` every ``period_s`` seconds.

    Args:
        node: the owning node (publisher and timer are created on it).
        counter: the counts to report.
        hardware_id: e.g. the skin frame or the measurement fingerprint.
        status_fn: optional ``() -> (level, message) | None`` to override the level/message
            (e.g. ERROR while the classifier sees a foreign measurement spec).
        extra_fn: optional ``() -> dict`` of further key/values (current fingerprint, rate...).
    """

    def __init__(self, node, counter: DropCounter, *, hardware_id: str = '', period_s: float = 1.0,
                 status_fn: Callable[[], tuple[int, str] | None] | None = None,
                 extra_fn: Callable[[], dict] | None = None):
        self._node = node
        self._counter = counter
        self.hardware_id = hardware_id
        self._status_fn = status_fn
        self._extra_fn = extra_fn
        self._last_dropped = 0
        self._name = f'{node.get_fully_qualified_name()}: messages'
        self._pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, PUBLISHER_QOS)
        self._timer = node.create_timer(period_s, self.publish)

    def publish(self) -> DiagnosticStatus:
        total = self._counter.total_dropped
        new_drops, self._last_dropped = total - self._last_dropped, total
        level = message = None
        if self._status_fn is not None:
            override = self._status_fn()
            if override is not None:
                level, message = override
        status = diagnostic_status(self._name, self._counter, hardware_id=self.hardware_id,
                                   level=level, message=message, new_drops=new_drops,
                                   extra=self._extra_fn() if self._extra_fn else None)
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self._node.get_clock().now().to_msg()
        self._pub.publish(msg)
        return status
