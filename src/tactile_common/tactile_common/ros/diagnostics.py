"""Per-node message counters, input health and their ``/diagnostics`` report.

Every node counts what it received, what it published and what it dropped, per reason (the
``reason`` code of :class:`tactile_common.ros.conversions.MessageError`, or a node-specific one such
as ``'foreign_spec'``). Every subscription made through
:meth:`tactile_common.ros.topics.Topic.subscription` also gets an :class:`InputMonitor`: messages
that never arrived (gaps in the publisher's sequence numbers, plus the middleware's own
``message_lost`` events) and when the last one arrived. :class:`DiagnosticsPublisher` publishes all
of it as one ``diagnostic_msgs/DiagnosticStatus`` (key/value pairs) at 1 Hz on the steady clock, the
way ``diagnostic_updater`` does for C++ drivers, so ``ros2 topic echo /diagnostics`` (or
rqt_runtime_monitor) shows them. What each key and level means: docs/reliability.md.
"""

from __future__ import annotations

import os
import time
from collections import Counter
from typing import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from tactile_common.ros.middleware.fastdds import publisher_event_callbacks
from tactile_common.ros.qos import PUBLISHER_QOS

DIAGNOSTICS_TOPIC = '/diagnostics'  # absolute: one aggregator for every namespace
OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR
#: Defaults of the input-health parameters (:data:`tactile_common.ros.params.INPUT_HEALTH_PARAMS`).
DEFAULT_STALE_TIMEOUT_S = 1.0
DEFAULT_MIN_RATE_HZ = 0.0
#: How often (steady seconds) the inputs are checked for silence between the regular reports, so
#: a stale input is reported within ``stale_timeout_s`` + this + scheduling, not at the next report.
STALE_CHECK_PERIOD_S = 0.05
#: use_sim_time: warn when the ROS clock has not moved for this long (steady time).
SIM_TIME_STALL_S = 2.0
#: ... at most this often.
SIM_TIME_WARN_PERIOD_S = 10.0


class InputMonitor:
    """What arrived on one subscription, and what never did.

    ``lost`` counts messages the publisher sent that this subscription never got: each message's
    ``publication_sequence_number`` (reported by the middleware with the message) should be the
    previous one + 1, whatever dropped it (the writer's or this reader's KEEP_LAST history
    overflowing, the transport). The number sequence is per publisher and the message info does
    not say which publisher sent it, so gaps are only counted while the topic has one publisher
    (``publishers``, refreshed at most every second); a publisher restart (the sequence starts
    over) or a late join starts a new baseline. ``lost_event`` is the middleware's own
    ``message_lost`` total, or None where the event is not registered
    (:func:`tactile_common.ros.middleware.fastdds.qos_events_allowed`: not on Fast DDS, whose event
    can deadlock the node; it also does not fire for a KEEP_LAST queue overflowing inside the
    subscriber - both measured, see docs/reliability.md).
    """

    def __init__(self, topic: str, stream: bool = True,
                 count_publishers: Callable[[], int] | None = None):
        self.topic = topic
        self.stream = stream      # a sensor stream (watched for silence) vs. a latched topic
        self.loss_expected = False   # loss by design (a keep-recent queue): counted, no WARN
        self.received = 0
        self.lost = 0
        self.lost_event: int | None = None   # set by on_message_lost once registered
        self.last_rx: float | None = None   # time.monotonic() of the last message
        self.created = time.monotonic()
        self._last_seq: int | None = None
        self._count_publishers = count_publishers
        self._publishers = 1
        self._publishers_at = -1e9

    def publishers(self) -> int:
        """Publishers of the topic (graph query, cached for 1 s)."""
        now = time.monotonic()
        if self._count_publishers is not None and now - self._publishers_at > 1.0:
            self._publishers, self._publishers_at = self._count_publishers(), now
        return self._publishers

    def on_message(self, info: dict | None) -> None:
        """Count one message; ``info`` is rclpy's message info dict (or None)."""
        self.received += 1
        self.last_rx = time.monotonic()
        seq = info.get('publication_sequence_number', 0) if info else 0
        if not seq:             # the middleware reports none
            return
        last, self._last_seq = self._last_seq, seq
        if last is not None and seq > last + 1 and self.publishers() <= 1:
            self.lost += seq - last - 1

    def on_message_lost(self, event) -> None:
        """``SubscriptionEventCallbacks(message_lost=...)``: the middleware's running total."""
        self.lost_event = int(event.total_count)

    @property
    def total_lost(self) -> int:
        """Messages known lost: the larger of the two counts (they may see the same loss)."""
        return max(self.lost, self.lost_event or 0)

    def silent_s(self, now: float | None = None) -> float:
        """Seconds since the last message (since creation if none arrived yet)."""
        now = time.monotonic() if now is None else now
        return now - (self.last_rx if self.last_rx is not None else self.created)


class DropCounter:
    """Counts received / published messages and drops per reason (plain integers, ~0.1 us each),
    and holds the :class:`InputMonitor` of each subscription (``inputs``, by resolved topic)."""

    def __init__(self):
        self.received = 0
        self.published = 0
        self.dropped: Counter = Counter()
        self.inputs: dict[str, InputMonitor] = {}

    def drop(self, reason: str, n: int = 1) -> int:
        """Count ``n`` dropped messages under ``reason``; return that reason's total so far."""
        self.dropped[reason] += n
        return self.dropped[reason]

    @property
    def total_dropped(self) -> int:
        return sum(self.dropped.values())

    @property
    def total_lost(self) -> int:
        return sum(m.total_lost for m in self.inputs.values())

    def summary(self) -> str:
        """``'shape: 2, non_finite: 1'`` (empty string when nothing was dropped)."""
        return ', '.join(f'{k}: {v}' for k, v in sorted(self.dropped.items()))

    def snapshot(self) -> dict[str, int]:
        """All counts as a flat dict: ``received``, ``published``, ``dropped``,
        ``dropped.<reason>``, ``lost`` and, per input topic, ``received.<topic>``, ``lost.<topic>``
        and, where the middleware's ``message_lost`` event is registered, ``lost_event.<topic>``."""
        out = {'received': self.received, 'published': self.published,
               'dropped': self.total_dropped}
        out.update({f'dropped.{k}': v for k, v in sorted(self.dropped.items())})
        out['lost'] = self.total_lost
        for topic, m in sorted(self.inputs.items()):
            out[f'received.{topic}'] = m.received
            out[f'lost.{topic}'] = m.lost
            if m.lost_event is not None:
                out[f'lost_event.{topic}'] = m.lost_event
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


def _steady_clock():
    from rclpy.clock import Clock, ClockType
    return Clock(clock_type=ClockType.STEADY_TIME)


class DiagnosticsPublisher:
    """Publishes a node's :class:`DropCounter` and input health on ``/diagnostics`` every
    ``period_s`` seconds of steady time (so it keeps reporting when use_sim_time freezes the ROS
    clock), and at once when a stream input goes silent or comes back.

    Level: the most severe of ``status_fn``'s (e.g. ERROR on a foreign measurement spec, WARN
    while the classifier waits for its spec: a node that cannot do its job says why) and WARN
    when something was dropped or lost since the last report, a stream input has been silent
    for more than the node's ``stale_timeout_s`` parameter (default 1 s), its rate over the last
    report fell below ``min_rate_hz`` (default 0 = off), or use_sim_time is on and the ROS clock
    does not advance; OK otherwise. The message joins the reasons, ``status_fn``'s first. Each
    input's change of state (waiting / ok / stale / slow) is logged once. Silence is checked
    every :data:`STALE_CHECK_PERIOD_S` on a timer (never per message): a change between stale
    and receiving publishes a report out of turn.

    Args:
        node: the owning node (publisher and timers are created on it).
        counter: the counts to report.
        hardware_id: e.g. the skin frame or the measurement fingerprint.
        status_fn: optional ``() -> (level, message) | None``: the node's own state (e.g.
            ERROR while the classifier sees a foreign measurement spec).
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
        self._last_lost = 0
        self._input_state: dict[str, str] = {}
        self._input_text: dict[str, str] = {}
        self._input_count: dict[str, tuple[int, float]] = {}
        self._input_since: dict[str, float] = {}
        self._clock_seen = (None, time.monotonic())   # (ROS clock ns, steady time it was read)
        self._sim_warned_at = -1e9
        self.sim_time_stalled = False
        self._name = f'{node.get_fully_qualified_name()}: messages'
        self._pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, PUBLISHER_QOS,
                                          event_callbacks=publisher_event_callbacks())
        self._timer = node.create_timer(period_s, self.publish, clock=_steady_clock())
        self._stale_timer = node.create_timer(STALE_CHECK_PERIOD_S, self.check_silence,
                                              clock=_steady_clock())

    def _limits(self) -> tuple[float, float]:
        p = getattr(self._node, 'p', None) or {}
        return (float(p.get('stale_timeout_s', DEFAULT_STALE_TIMEOUT_S)),
                float(p.get('min_rate_hz', DEFAULT_MIN_RATE_HZ)))

    def input_problems(self, now: float | None = None, judge_rate: bool = True) -> list[str]:
        """Update each stream input's state, log its changes; the problems, for the message.
        ``judge_rate`` False (a report out of turn): silence only, rates and their windows kept
        as the last regular report left them."""
        now = time.monotonic() if now is None else now
        stale_s, min_rate = self._limits()
        logger = self._node.get_logger()
        problems = []
        for topic, m in sorted(self._counter.inputs.items()):
            if not m.stream:
                continue
            previous = self._input_state.get(topic, 'starting')
            if judge_rate:
                count0, t0 = self._input_count.get(topic, (m.received, m.created))
                self._input_count[topic] = (m.received, now)
                rate = (m.received - count0) / (now - t0) if now > t0 else 0.0
                # the rate is judged over a whole report period of flowing data (not the period
                # in which data started or resumed)
                judged = previous in ('ok', 'slow') and t0 >= self._input_since.get(topic, now)
            else:
                rate, judged = 0.0, False
            silent = m.silent_s(now)
            if silent > stale_s:
                state = 'waiting' if m.last_rx is None else 'stale'
                text = (f'no message on {topic} yet ({silent:.1f} s)' if m.last_rx is None else
                        f'{topic} silent for {silent:.1f} s (stale_timeout_s {stale_s:g})')
            elif min_rate > 0 and judged and rate < min_rate:
                state, text = 'slow', f'{topic} at {rate:.1f} Hz, below min_rate_hz {min_rate:g}'
            elif not judge_rate and previous == 'slow':
                state, text = previous, self._input_text.get(topic, '')
            else:
                state, text = ('ok', '') if m.last_rx is not None else ('starting', '')
            if state != previous:
                self._input_state[topic] = state
                self._input_since[topic] = now
                if text:
                    logger.warning(f'input {text}')
                elif previous != 'starting':
                    logger.info(f'input {topic} receiving again'
                                + (f' ({rate:.1f} Hz)' if judge_rate else ''))
            self._input_text[topic] = text
            if text:
                problems.append(text)
        return problems

    def check_silence(self) -> bool:
        """The staleness timer: publish a report out of turn when a stream input has gone
        silent for longer than ``stale_timeout_s`` or has come back since the last report.
        Returns whether it published."""
        inputs = self._counter.inputs
        if not inputs:
            return False
        now = time.monotonic()
        stale_s = self._limits()[0]
        for topic, m in inputs.items():
            if not m.stream:
                continue
            silent = m.silent_s(now) > stale_s
            was_silent = self._input_state.get(topic, 'starting') in ('stale', 'waiting')
            if silent != was_silent and (silent or m.last_rx is not None):
                self.publish(out_of_turn=True)
                return True
        return False

    def sim_time_problem(self, now: float | None = None) -> str | None:
        """Why the ROS clock does not advance under use_sim_time (warned every 10 s), or None."""
        now = time.monotonic() if now is None else now
        node = self._node
        try:
            sim = node.get_parameter('use_sim_time').value
        except Exception:  # noqa: BLE001 - a node without the parameter cannot be on sim time
            sim = False
        if not sim:
            self.sim_time_stalled = False
            self._clock_seen = (None, now)
            return None
        clock_ns = node.get_clock().now().nanoseconds
        seen_ns, since = self._clock_seen
        if seen_ns != clock_ns:
            self._clock_seen = (clock_ns, now)
            self.sim_time_stalled = False
            return None
        if now - since < SIM_TIME_STALL_S:
            return None
        self.sim_time_stalled = True
        from rclpy.time_source import CLOCK_TOPIC  # '/clock', what rclpy's time source reads
        publishers = node.count_publishers(CLOCK_TOPIC)
        why = ('no node publishes /clock' if publishers == 0 else
               f'{publishers} /clock publisher(s) matched, but they publish nothing')
        text = (f'use_sim_time is true and the ROS clock has not advanced for {now - since:.0f} s '
                f'(it reads {clock_ns / 1e9:.3f} s): {why}, so timers on the ROS clock do not fire '
                'and stamps stand still; publish /clock or set use_sim_time:=false')
        if now - self._sim_warned_at >= SIM_TIME_WARN_PERIOD_S:
            self._sim_warned_at = now
            node.get_logger().warning(text)
        return text

    def publish(self, out_of_turn: bool = False) -> DiagnosticStatus:
        """Publish one report (the timer's, or ``out_of_turn`` from :meth:`check_silence`)."""
        now = time.monotonic()
        total = self._counter.total_dropped
        new_drops, self._last_dropped = total - self._last_dropped, total
        lost = sum(m.total_lost for m in self._counter.inputs.values() if not m.loss_expected)
        new_lost, self._last_lost = lost - self._last_lost, lost
        problems = []
        if new_drops > 0:
            problems.append(f'dropped {new_drops} message(s) since last report '
                            f'({self._counter.summary()})')
        if new_lost > 0:
            per_topic = ', '.join(f'{t}: {m.total_lost}'
                                  for t, m in sorted(self._counter.inputs.items())
                                  if m.total_lost)
            problems.append(f'lost {new_lost} message(s) in transport since last report '
                            f'(total {per_topic})')
        problems += self.input_problems(now, judge_rate=not out_of_turn)
        sim = self.sim_time_problem(now)
        if sim:
            problems.append(sim)
        level = WARN if problems else OK
        own = self._status_fn() if self._status_fn is not None else None
        if own is not None:
            own_level, own_message = own
            level = max(level, own_level)
            problems.insert(0, own_message)
        message = '; '.join(problems) if problems else 'ok'
        extra = {f'silent_s.{t}': f'{m.silent_s(now):.2f}'
                 for t, m in sorted(self._counter.inputs.items()) if m.stream}
        extra['sim_time_stalled'] = self.sim_time_stalled
        extra.update(self._extra_fn() if self._extra_fn else {})
        status = diagnostic_status(self._name, self._counter, hardware_id=self.hardware_id,
                                   level=level, message=message, extra=extra)
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self._node.get_clock().now().to_msg()
        self._pub.publish(msg)
        return status


#: How long (s) a node that refuses to start waits for a /diagnostics subscriber to tell why.
FAILURE_REPORT_ENV = 'TACTILE_FAILURE_REPORT_S'
DEFAULT_FAILURE_REPORT_S = 1.0


def failure_report_s() -> float:
    """``$TACTILE_FAILURE_REPORT_S`` (seconds, >= 0), default :data:`DEFAULT_FAILURE_REPORT_S`."""
    try:
        return max(0.0, float(os.environ.get(FAILURE_REPORT_ENV, DEFAULT_FAILURE_REPORT_S)))
    except ValueError:
        return DEFAULT_FAILURE_REPORT_S


def report_startup_failure(context, name: str, reason: str, *, node=None, namespace: str = '',
                           wait_s: float | None = None) -> bool:
    """Publish one ERROR status ``'<fqn>: messages'`` with ``reason`` on /diagnostics for a node
    that refuses to start, so a monitor (rqt_runtime_monitor, ``tactile view``) says why it is
    gone. ``node``: the node itself if it was built, else a node named ``name`` (in
    ``namespace``) is made in ``context`` (the command line's remaps apply). Waits up to ``wait_s``
    (default :func:`failure_report_s`) for a subscriber, then as long for it to acknowledge.
    Returns whether a subscriber was there. Never raises: the exit it precedes matters more."""
    import rclpy

    wait_s = failure_report_s() if wait_s is None else wait_s
    own = None
    try:
        if node is None:
            node = own = rclpy.create_node(name, namespace=namespace or None, context=context,
                                           enable_rosout=False, start_parameter_services=False)
        pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, PUBLISHER_QOS,
                                    event_callbacks=publisher_event_callbacks())
        deadline = time.monotonic() + wait_s
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.02)
        heard = pub.get_subscription_count() > 0
        status = DiagnosticStatus(level=ERROR, name=f'{node.get_fully_qualified_name()}: messages',
                                  message=f'refused to start: {reason}',
                                  values=[KeyValue(key='state', value='refused to start')])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = node.get_clock().now().to_msg()
        pub.publish(msg)
        if heard:
            from rclpy.duration import Duration
            pub.wait_for_all_acked(Duration(nanoseconds=int(wait_s * 1e9)))
        node.destroy_publisher(pub)
        return heard
    except Exception:  # noqa: BLE001 - a failing report must not hide the startup error
        return False
    finally:
        if own is not None:
            own.destroy_node()
