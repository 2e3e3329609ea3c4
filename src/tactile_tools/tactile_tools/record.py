"""``record``: write live topics into a rosbag2 MCAP bag, like ``ros2 bag record``.

    tactile record -o BAG (--topics /a /b ... | --all) [--duration S] [--max-messages N]
           [--discovery-timeout S] [--flush-interval S]
    tactile record --recover BROKEN_BAG -o NEW_BAG

Topic types come from the graph; each topic is subscribed once it has a publisher, with a QoS
that matches every publisher (reliable + keep-all if all offer reliable, so nothing is dropped
in the recorder; transient local if all offer it, so latched messages are recorded). Payloads
are taken raw (CDR bytes) and written with their DDS receive time.

``--duration S`` records S seconds of receive time from the first message (discovery can take
seconds, which are not recorded), so the bag spans S seconds; if no message comes within
``--discovery-timeout``, the S seconds start then. SIGINT/SIGTERM (or the end of the duration, or
the message limit) end the recording at that moment: what DDS had received until then is still
taken from the queues and written, anything received later is not, and the bag is closed.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from pathlib import Path

from tactile_common.ros.session import StopRequest, ros_context, tool_node
from tactile_tools.pipes import say

#: Topics every node creates; never worth recording with --all.
IGNORED_WITH_ALL = ('/rosout', '/parameter_events')
#: How often the graph is polled for new topics (s).
POLL_PERIOD_S = 0.5
#: Drain at the end: stop once no message received before the end has come for this long (s)...
DRAIN_IDLE_S = 0.2
#: ... and after this long in any case (s).
DRAIN_MAX_S = 5.0


class UsageError(ValueError):
    """Bad command-line input: printed without a traceback, exit code 2."""


def message_class(type_name: str):
    """``'sensor_msgs/msg/Image'`` -> the generated Python class (import of ``<pkg>.msg``)."""
    parts = type_name.split('/')
    if len(parts) != 3 or parts[1] != 'msg' or not all(parts):
        raise UsageError(f'not a ROS 2 message type name: {type_name!r}')
    try:
        module = importlib.import_module(f'{parts[0]}.msg')
        return getattr(module, parts[2])
    except (ImportError, AttributeError):
        raise UsageError(f'message type {type_name} is not installed') from None


def subscription_qos(publisher_profiles, *, lossless: bool = True):
    """A subscription QoS compatible with every profile in ``publisher_profiles``.

    Reliable only if all publishers offer reliable (a reliable reader does not match a best-effort
    writer), transient local only if all offer it. ``lossless`` reliable subscriptions keep all
    samples so a slow reader back-pressures the writers instead of overwriting unread data.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    profiles = list(publisher_profiles)
    reliable = bool(profiles) and all(p.reliability == ReliabilityPolicy.RELIABLE
                                      for p in profiles)
    latched = bool(profiles) and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                     for p in profiles)
    history = HistoryPolicy.KEEP_ALL if (reliable and lossless) else HistoryPolicy.KEEP_LAST
    return QoSProfile(history=history, depth=1000,
                      reliability=ReliabilityPolicy.RELIABLE if reliable
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE)


def bag_qos(profile):
    """rclpy ``QoSProfile`` (as reported by the graph) -> rosbags ``Qos`` for the metadata."""
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    def t(duration):
        sec, nsec = divmod(int(duration.nanoseconds), 1_000_000_000)
        return QosTime(sec=sec, nsec=nsec)

    return Qos(history=QosHistory(int(profile.history)), depth=int(profile.depth),
               reliability=QosReliability(int(profile.reliability)),
               durability=QosDurability(int(profile.durability)),
               deadline=t(profile.deadline), lifespan=t(profile.lifespan),
               liveliness=QosLiveliness(int(profile.liveliness)),
               liveliness_lease_duration=t(profile.liveliness_lease_duration),
               avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


class GraphRecorder:
    """Subscribes to topics as they appear and writes their raw payloads to a bag.

    Args:
        node: the rclpy node to subscribe with.
        bag_path: bag directory, created at the first subscription.
        topics: topic names to record, or None for every topic with a publisher.
        max_messages: stop accepting messages after this many in total (None: no limit).
        flush_interval_s: see :class:`tactile_tools.io.bag_record.BagRecorder`.
        duration_s: record this many seconds of receive time from the first message (None:
            until :meth:`end_at`).

    Messages received after ``end_ns`` (the first message + ``duration_s``, or the moment
    :meth:`end_at` was called) are not written; ``past_end`` holds the topics that delivered one.
    """

    def __init__(self, node, bag_path: Path, topics: list[str] | None,
                 max_messages: int | None = None, flush_interval_s: float = 1.0,
                 duration_s: float | None = None):
        self.node = node
        self.bag_path = bag_path
        self.topics = topics
        self.max_messages = max_messages
        self.flush_interval_s = flush_interval_s
        self.duration_s = duration_s
        self.bag = None
        self.total = 0
        self.first_ns: int | None = None
        self.end_ns: int | None = None
        self.past_end: set[str] = set()
        self.last_write = time.monotonic()   # when a message was last written (monotonic)
        self._subscriptions = {}

    @property
    def subscribed(self) -> list[str]:
        return [name for name, sub in self._subscriptions.items() if sub is not None]

    @property
    def full(self) -> bool:
        return self.max_messages is not None and self.total >= self.max_messages

    def start_window(self, t_ns: int) -> None:
        """The duration starts at ``t_ns`` (receive time) unless it has started already."""
        if self.first_ns is None:
            self.first_ns = t_ns
            if self.duration_s is not None:
                self.end_at(t_ns + int(self.duration_s * 1e9))

    def end_at(self, t_ns: int) -> None:
        """Write nothing received after ``t_ns`` (ns since the epoch, the receive-time clock)."""
        self.end_ns = t_ns if self.end_ns is None else min(self.end_ns, t_ns)

    def ended(self, now_ns: int) -> bool:
        return self.end_ns is not None and now_ns >= self.end_ns

    @property
    def drained(self) -> bool:
        """Every subscribed topic has delivered a message from after the end: as each topic's
        messages arrive in order, nothing from before the end is left in its queue."""
        return self.end_ns is not None and set(self.subscribed) <= self.past_end

    def poll(self) -> None:
        """Subscribe to wanted topics that now have publishers."""
        from tactile_common.ros.middleware.fastdds import subscription_event_callbacks
        from tactile_tools.io.bag_record import BagRecorder, BagWriteError

        for name, types in self.node.get_topic_names_and_types():
            if name in self._subscriptions:
                continue
            if self.topics is None:
                if name in IGNORED_WITH_ALL:
                    continue
            elif name not in self.topics:
                continue
            if len(types) != 1:
                say(f'record: skipping {name}: it has several types {types}')
                self._subscriptions[name] = None
                continue
            infos = self.node.get_publishers_info_by_topic(name)
            if not infos:
                continue  # only subscribers so far: wait for a publisher to learn its QoS
            try:
                msg_cls = message_class(types[0])
            except UsageError as exc:
                say(f'record: skipping {name}: {exc}')
                self._subscriptions[name] = None
                continue
            profiles = [i.qos_profile for i in infos]
            if self.bag is None:
                self.bag = BagRecorder(self.bag_path, flush_interval_s=self.flush_interval_s)
            try:
                self.bag.add_topic(name, types[0], [bag_qos(p) for p in profiles])
            except BagWriteError as exc:  # e.g. a custom type the rosbags typestore lacks
                say(f'record: skipping {name}: {exc}')
                self._subscriptions[name] = None
                continue
            self._subscriptions[name] = self.node.create_subscription(
                msg_cls, name, self._callback(name), subscription_qos(profiles), raw=True,
                event_callbacks=subscription_event_callbacks())

    def _callback(self, topic: str):
        def on_message(cdr: bytes, info: dict) -> None:
            if self.full:
                return
            # DDS receive time, not the (later) moment the executor ran this callback.
            t_ns = info.get('received_timestamp') or time.time_ns()
            self.start_window(t_ns)
            if self.end_ns is not None and t_ns > self.end_ns:
                self.past_end.add(topic)
                return
            self.bag.write(topic, cdr, t_ns)
            self.total += 1
            self.last_write = time.monotonic()
        return on_message

    def drain(self, spin_once) -> None:
        """After the end: take what DDS received before it from the queues, until every topic
        has delivered a later message, none from before the end has come for DRAIN_IDLE_S, or
        DRAIN_MAX_S have passed (a backlog of earlier messages is written whole up to that)."""
        start = time.monotonic()
        self.last_write = start
        while not self.full and not self.drained:
            now = time.monotonic()
            if now - self.last_write >= DRAIN_IDLE_S or now - start >= DRAIN_MAX_S:
                return
            spin_once(0.01)

    def close(self) -> dict[str, int]:
        """Close the bag (if one was created); per-topic message counts."""
        if self.bag is None:
            return {}
        self.bag.close()
        return dict(self.bag.counts)


def parse_args(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog='tactile record',
        description='Write live topics into a rosbag2 MCAP bag, like ros2 bag record.')
    p.add_argument('-o', '--output', required=True, type=Path,
                   help='bag directory to create (must not exist)')
    which = p.add_mutually_exclusive_group()
    which.add_argument('--topics', nargs='+', metavar='TOPIC', help='topics to record')
    which.add_argument('--all', action='store_true',
                       help='record every topic with a publisher '
                            '(except /rosout and /parameter_events)')
    which.add_argument('--recover', type=Path, metavar='BROKEN_BAG',
                       help='copy the intact messages of an unfinished bag into -o, then exit')
    p.add_argument('--duration', type=float, metavar='S',
                   help='record S seconds from the first message (the bag spans S seconds)')
    p.add_argument('--max-messages', type=int, metavar='N', help='stop after N messages in total')
    p.add_argument('--discovery-timeout', type=float, default=10.0, metavar='S',
                   help='fail if none of --topics has a publisher after S seconds; with '
                        '--duration, its seconds start then at the latest (default 10)')
    p.add_argument('--flush-interval', type=float, default=1.0, metavar='S',
                   help='write buffered messages to disk at least every S seconds (default 1): '
                        'at most this much is lost on SIGKILL')
    args = p.parse_args(argv)
    if not (args.topics or args.all or args.recover):
        p.error('give --topics TOPIC ..., --all or --recover BAG')
    if args.topics:
        bad = [t for t in args.topics if not t.startswith('/')]
        if bad:
            p.error(f'topic names must be absolute (start with /): {" ".join(bad)}')
    for name in ('duration', 'discovery_timeout'):
        v = getattr(args, name)
        if v is not None and not v > 0:
            p.error(f'--{name.replace("_", "-")} must be > 0, got {v}')
    if args.flush_interval < 0:
        p.error(f'--flush-interval must be >= 0, got {args.flush_interval}')
    if args.max_messages is not None and args.max_messages < 1:
        p.error(f'--max-messages must be >= 1, got {args.max_messages}')
    if args.output.exists():
        p.error(f'{args.output} already exists, not overwriting')
    return args


def _recover(args: argparse.Namespace) -> int:
    from tactile_tools.io.bag_record import BagWriteError, recover_bag

    try:
        counts = recover_bag(args.recover, args.output)
    except (BagWriteError, OSError) as exc:
        say(f'record: error: {exc}')
        return 2
    total = sum(counts.values())
    say(f'record: recovered {total} messages on {len(counts)} topics into {args.output}')
    return 0


def main(argv: list[str] | None = None) -> int:
    # SIGINT/SIGTERM only set a flag: the main loop drains DDS and closes the bag itself (rclpy's
    # own handler would shut the context down with samples still undelivered). Installed first,
    # so a Ctrl-C while rclpy imports is not lost.
    with StopRequest() as stop:
        return _record(sys.argv if argv is None else argv, stop)


def _record(argv: list[str], stop: StopRequest) -> int:
    from rclpy.utilities import remove_ros_args

    args = parse_args(remove_ros_args(argv)[1:])
    if args.recover:
        if stop:
            return 0
        stop.restore()              # a batch job: Ctrl-C interrupts it as usual
        return _recover(args)

    if stop:
        return 0
    with ros_context(argv):
        return _record_graph(args, tool_node('tactile_record'), stop)


def _record_graph(args, node, stop: StopRequest) -> int:
    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor()
    executor.add_node(node)
    recorder = GraphRecorder(node, args.output, args.topics, args.max_messages,
                             args.flush_interval, duration_s=args.duration)
    start = time.monotonic()
    next_poll = start
    code = 0
    try:
        while not stop and not recorder.full and not recorder.ended(time.time_ns()):
            now = time.monotonic()
            if args.duration is not None and now - start >= args.discovery_timeout:
                recorder.start_window(time.time_ns())    # nothing came: the seconds start now
            if now >= next_poll:
                recorder.poll()
                next_poll = now + POLL_PERIOD_S
                if (args.topics and not recorder.subscribed
                        and now - start >= args.discovery_timeout):
                    say(f'record: error: none of {" ".join(args.topics)} has a publisher after '
                        f'{args.discovery_timeout:g} s')
                    code = 2
                    break
            executor.spin_once(timeout_sec=0.05)
            if recorder.bag is not None:
                recorder.bag.tick(time.time_ns())
        recorder.end_at(time.time_ns())       # a signal or the limit: nothing received later
        recorder.drain(lambda t: executor.spin_once(timeout_sec=t))
    finally:
        counts = recorder.close()
        executor.shutdown()
        node.destroy_node()
    if recorder.bag is not None:
        missing = sorted(set(args.topics or ()) - set(counts))
        summary = ', '.join(f'{t}: {n}' for t, n in counts.items())
        say(f'record: wrote {sum(counts.values())} messages to {args.output} ({summary})')
        if missing:
            say(f'record: warning: never saw a publisher on {" ".join(missing)}')
    elif code == 0:
        say('record: no topic was recorded, no bag written')
    return code


if __name__ == '__main__':
    sys.exit(main())
