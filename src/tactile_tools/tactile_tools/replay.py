"""``replay``: publish the messages of a rosbag2 bag onto their topics, like ``ros2 bag play``.

    replay BAG [--rate R] [--topics /a ...] [--remap /src:=/dst ...] [--loop]
               [--wait-subscribers S] [--ack-timeout S]

Each message's recorded CDR bytes are published unchanged (no deserialization) at the recorded
timing scaled by ``--rate``. ``--rate 0`` is the lossless mode: back to back through keep-all
publishers, so reliable keep-all subscribers (``compressor_node -p reliable_input:=true``) get
every message (the reliable protocol holds replay back while they have not acknowledged), and at
the end replay waits until they have acknowledged everything; if they do not within
``--ack-timeout`` it exits 3 naming the topics. Best-effort subscribers can lose messages under
that load (or at any rate their executor cannot follow): replay prints, per subscriber node that
publishes /diagnostics, how many of the published messages it received and lost (from its
``received.<topic>`` count), and names the best-effort subscribers it cannot account for. End to
end: for every published frame topic (``<ns>/tactile/image`` or ``<ns>/tactile/measurements``)
whose ``<ns>/tactile/label`` has a publisher (a live classifier), replay subscribes to the labels
and says how many of the frames it published got one (matched by stamp). If a subscriber lost
frames or frames got no label, replay exits 4 (``--allow-loss``: a warning, exit 0).
Publishers are reliable;
topics whose recorded publishers were all transient local (the measurement spec) are
re-published latched. ``--remap`` streams a generated dataset bag into the live graph, e.g.
``--remap /dataset/r64/image:=/tactile/image /dataset/label:=/tactile/true_label``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from tactile_common.ros.session import StopRequest, ros_context, tool_node
from tactile_tools.pipes import say
from tactile_tools.record import UsageError, message_class

#: Final wait for reliable subscribers' acknowledgements: a slow subscriber drains a full keep-all
#: history at its own pace (thousands of messages on a loaded machine).
ACK_TIMEOUT_S = 60.0
#: --rate 0: give up when a full keep-all history has not drained for this long.
STALL_TIMEOUT_S = 10.0
#: Exit code when reliable subscribers did not acknowledge everything.
EXIT_NOT_ACKED = 3
#: Exit code when a subscriber replay can see lost frames, or frames got no label end to end.
EXIT_LOST = 4
#: End to end: the label count has settled when it has not changed for this long (s).
LABELS_SETTLED_S = 1.0
#: How long the end-of-replay loss report waits for the subscribers' /diagnostics to settle.
REPORT_TIMEOUT_S = 6.0
NAME_TIMEOUT_S = 5.0      # s: how long the loss report waits for rmw to name each subscriber


def split_ros_args(argv: list[str]) -> tuple[list[str], list[str]]:
    """``argv[1:]`` -> (own arguments, ``--ros-args ... [--]`` sections).

    Not ``rclpy.utilities.remove_ros_args``: rcl treats any bare ``from:=to`` argument as a
    (deprecated) node remap rule and strips it, which would swallow our ``--remap`` values and
    also remap this node's publishers. Only explicit ``--ros-args`` sections go to ``rclpy.init``.
    """
    own, ros, in_ros = [], [], False
    for arg in argv[1:]:
        if arg == '--ros-args':
            in_ros = True
            ros.append(arg)
        elif in_ros and arg == '--':
            in_ros = False
            ros.append(arg)
        else:
            (ros if in_ros else own).append(arg)
    return own, ros


def parse_remaps(items: list[str]) -> dict[str, str]:
    """``['/a:=/b', ...]`` -> ``{'/a': '/b'}``; raises UsageError for malformed items."""
    remap = {}
    for item in items:
        src, sep, dst = item.partition(':=')
        if not sep or not src.startswith('/') or not dst.startswith('/'):
            raise UsageError(f'--remap expects /from:=/to with absolute names, got {item!r}')
        remap[src] = dst
    return remap


def parse_args(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog='tactile replay',
        description='Publish the messages of a rosbag2 bag onto their topics, like ros2 bag play.')
    p.add_argument('bag', type=Path, help='rosbag2 directory (metadata.yaml + .mcap)')
    p.add_argument('--rate', type=float, default=1.0,
                   help='speed factor of the recorded timing; 0 = back to back through '
                        'keep-all reliable publishers (default 1)')
    p.add_argument('--topics', nargs='+', metavar='TOPIC',
                   help='replay only these recorded topics (names before remapping)')
    p.add_argument('--remap', nargs='+', default=[], metavar='FROM:=TO',
                   help='publish recorded topic FROM on TO')
    p.add_argument('--loop', action='store_true', help='start over at the end until interrupted')
    p.add_argument('--wait-subscribers', type=float, default=None, metavar='S',
                   help='before publishing, wait up to S s until every topic has a subscriber '
                        '(default 10 with --rate 0, else 0)')
    p.add_argument('--ack-timeout', type=float, default=ACK_TIMEOUT_S, metavar='S',
                   help='at the end, wait up to S s until reliable subscribers have acknowledged '
                        f'every message; exit {EXIT_NOT_ACKED} if not (default {ACK_TIMEOUT_S:g})')
    p.add_argument('--no-loss-report', action='store_true',
                   help="skip the reports of best-effort subscribers' losses and of the labels "
                        'that reached the end (saves ~2 s)')
    p.add_argument('--allow-loss', action='store_true',
                   help=f'only warn when frames were lost (default: exit {EXIT_LOST})')
    args = p.parse_args(argv)
    if not args.ack_timeout > 0:
        p.error(f'--ack-timeout must be > 0, got {args.ack_timeout}')
    if not args.rate >= 0:
        p.error(f'--rate must be >= 0, got {args.rate}')
    if args.wait_subscribers is None:
        args.wait_subscribers = 10.0 if args.rate == 0 else 0.0
    if args.wait_subscribers < 0:
        p.error(f'--wait-subscribers must be >= 0, got {args.wait_subscribers}')
    try:
        args.remap = parse_remaps(args.remap)
    except UsageError as exc:
        p.error(str(exc))
    return args


def open_bag(path: Path):
    """An opened ``rosbags.rosbag2.Reader``; raises UsageError naming the bag."""
    from rosbags.rosbag2 import Reader
    from rosbags.rosbag2.errors import ReaderError

    if not path.exists():
        raise UsageError(f'{path}: no such bag')
    try:
        reader = Reader(path)
        reader.open()
    except (ReaderError, OSError) as exc:
        raise UsageError(f'{path}: not a readable rosbag2 bag ({exc}); if it was left by a killed '
                         f'`tactile record`, run `tactile record --recover {path} -o '
                         'FIXED_BAG`') from None
    return reader


def is_latched(connection) -> bool:
    """Whether every recorded publisher of ``connection`` offered transient local durability."""
    from rosbags.interfaces import QosDurability

    offers = connection.ext.offered_qos_profiles
    return bool(offers) and all(q.durability == QosDurability.TRANSIENT_LOCAL for q in offers)


class NotAcked(RuntimeError):
    """Reliable subscribers did not acknowledge: messages may be lost."""


# what rmw reports for an endpoint whose node is not known yet: DDS discovers the endpoint first
# and learns its node from the participant's ros_discovery_info message, which can come seconds
# later on a loaded machine
UNKNOWN_NODE_NAME = '_NODE_NAME_UNKNOWN_'


def best_effort_subscribers(node, topic: str, resolve_timeout_s: float = 0.0) -> list[str]:
    """Fully qualified names of the nodes with a best-effort subscription on ``topic``.

    With ``resolve_timeout_s`` > 0, waits up to that long until every subscription's node is
    known (a name still unknown at the deadline is returned as rmw reports it).
    """
    from rclpy.qos import ReliabilityPolicy

    deadline = time.monotonic() + resolve_timeout_s
    while True:
        infos = [i for i in node.get_subscriptions_info_by_topic(topic)
                 if i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT]
        if all(i.node_name != UNKNOWN_NODE_NAME for i in infos) or time.monotonic() >= deadline:
            break
        time.sleep(0.05)
    return sorted({f'{i.node_namespace.rstrip("/")}/{i.node_name}' for i in infos})


class LossReport:
    """What best-effort subscribers received of what replay published, from their /diagnostics.

    Every node of this project reports ``received.<topic>`` per input on /diagnostics (status
    name ``'<node fqn>: messages'``). A baseline is taken before publishing; at the end the
    report waits until each subscriber's count has stopped changing, so messages still queued in
    it are not counted as lost. lost = published - (received at end - received before).
    """

    def __init__(self, node, topics: list[str]):
        from tactile_common.ros.middleware.fastdds import subscription_event_callbacks
        from tactile_common.ros.topics import DIAGNOSTICS

        self.topics = topics
        self.subscribers = {t: best_effort_subscribers(node, t) for t in topics}
        self.latest: dict[str, tuple[float, dict]] = {}   # node fqn -> (receive time, values)
        self._node = node
        # a plain subscription: replay reads the counts, it is not an input to be counted itself
        node.create_subscription(DIAGNOSTICS.msg_type, DIAGNOSTICS.name, self._on_diagnostics,
                                 DIAGNOSTICS.subscriber_qos,
                                 event_callbacks=subscription_event_callbacks())
        self.baseline: dict[tuple[str, str], int] = {}

    def _on_diagnostics(self, msg):
        now = time.monotonic()
        for status in msg.status:
            fqn, _, kind = status.name.rpartition(': ')
            if kind == 'messages':
                self.latest[fqn] = (now, {kv.key: kv.value for kv in status.values})

    def _count(self, fqn: str, topic: str) -> int | None:
        entry = self.latest.get(fqn)
        if entry is None or f'received.{topic}' not in entry[1]:
            return None
        return int(entry[1][f'received.{topic}'])

    def take_baseline(self, timeout_s: float = 2.5) -> None:
        """The ``received.<topic>`` counts of every node reporting on /diagnostics, once each
        /diagnostics publisher has reported (node names may not be discovered yet)."""
        deadline = time.monotonic() + timeout_s
        while (len(self.latest) < self._node.count_publishers('/diagnostics')
               and time.monotonic() < deadline):
            time.sleep(0.05)
        self.baseline = {(f, t): self._count(f, t) for f in list(self.latest) for t in self.topics
                         if self._count(f, t) is not None}

    def finish(self, published: dict[str, int],
               timeout_s: float = REPORT_TIMEOUT_S) -> tuple[list[str], int]:
        """Lines of the loss report, once the subscribers' counts have settled, and the total
        lost by the subscribers that report their counts."""
        start = time.monotonic()
        for topic in self.topics:  # the names, once rmw knows the subscribers' nodes
            self.subscribers[topic] = best_effort_subscribers(self._node, topic,
                                                              resolve_timeout_s=NAME_TIMEOUT_S)
        pairs = [(f, t) for t in self.topics for f in self.subscribers[t]
                 if (f, t) in self.baseline]
        settled: dict[tuple[str, str], int] = {}
        last: dict[tuple[str, str], tuple[int, float]] = {}
        while len(settled) < len(pairs) and time.monotonic() - start < timeout_s:
            for pair in pairs:
                if pair in settled:
                    continue
                entry = self.latest.get(pair[0])
                count = self._count(*pair)
                if entry is None or count is None or entry[0] < start:
                    continue
                if count - self.baseline[pair] >= published.get(pair[1], 0):
                    settled[pair] = count
                elif pair in last and last[pair][0] == count and entry[0] > last[pair][1]:
                    settled[pair] = count          # unchanged over two fresh reports
                elif pair not in last or entry[0] > last[pair][1]:
                    last[pair] = (count, entry[0])
            time.sleep(0.05)
        lines, total_lost = [], 0
        for topic in self.topics:
            n = published.get(topic, 0)
            for fqn in self.subscribers[topic]:
                pair = (fqn, topic)
                if pair in settled:
                    got = settled[pair] - self.baseline[pair]
                    lost = max(0, n - got)
                    total_lost += lost
                    lines.append(f'{topic}: best-effort subscriber {fqn} received {got} of {n}'
                                 + (f', LOST {lost}' if lost else ', lost none'))
                else:
                    lines.append(f'{topic}: best-effort subscriber {fqn} does not report '
                                 "received.<topic> on /diagnostics: what it lost is unknown")
        return lines, total_lost


class Spinner:
    """Spins ``node`` on an executor of its own in a thread, for the reports' subscriptions
    (the publish loop runs in the main thread)."""

    def __init__(self, node):
        import threading

        from rclpy.executors import SingleThreadedExecutor

        self._executor = SingleThreadedExecutor(context=node.context)
        self._executor.add_node(node)
        self._running = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        while self._running:
            try:
                self._executor.spin_once(timeout_sec=0.1)
            except Exception:  # noqa: BLE001 - context shut down under us at exit
                return

    def close(self):
        self._running = False
        self._thread.join(timeout=1.0)


def label_topic_of(frame_topic: str) -> str | None:
    """``/left/tactile/image`` (or ``.../tactile/measurements``) -> ``/left/tactile/label``: the
    topic contract's label topic of the chain that frame topic feeds; None for other topics."""
    from tactile_common.ros.topics import IMAGE, LABEL, MEASUREMENTS

    for frames in (IMAGE.name, MEASUREMENTS.name):
        if frame_topic == '/' + frames or frame_topic.endswith('/' + frames):
            return frame_topic[:-len(frames)] + LABEL.name
    return None


class EndToEnd:
    """The labels of the live graph for the frames replay publishes, matched by stamp.

    For each frame topic whose label topic has a publisher (a classifier), a subscription
    matching the label publishers' QoS counts the labels whose stamp is one of the published
    frames' (labels of other sources are ignored)."""

    def __init__(self, node, frame_topics: list[str]):
        from std_msgs.msg import Header

        from tactile_common.ros.middleware.fastdds import subscription_event_callbacks
        from tactile_tools.record import subscription_qos

        self.chains = {}          # frame topic -> label topic
        self._expected = {}       # frame topic -> label publishers seen at the start
        for topic in frame_topics:
            label = label_topic_of(topic)
            if label is not None and node.count_publishers(label) > 0:
                self.chains[topic] = label
                self._expected[topic] = node.count_publishers(label)
        self.published = {t: set() for t in self.chains}     # stamps (ns) of the frames
        self.labelled = {t: set() for t in self.chains}      # ... that got a label
        self._subs = {}
        for topic, label in self.chains.items():
            profiles = [i.qos_profile for i in node.get_publishers_info_by_topic(label)]
            self._subs[topic] = node.create_subscription(
                Header, label, self._on_label(topic), subscription_qos(profiles),
                event_callbacks=subscription_event_callbacks())
        self.changed_at = time.monotonic()

    def _on_label(self, topic: str):
        published, labelled = self.published[topic], self.labelled[topic]

        def on_label(msg):
            stamp = msg.stamp.sec * 1_000_000_000 + msg.stamp.nanosec
            if stamp in published and stamp not in labelled:
                labelled.add(stamp)
                self.changed_at = time.monotonic()
        return on_label

    def wait_matched(self, timeout_s: float = 5.0) -> None:
        """Until each label subscription is matched with its topic's publishers (labels sent
        before would be missed)."""
        deadline = time.monotonic() + timeout_s
        for topic, sub in self._subs.items():
            while sub.get_publisher_count() < self._expected[topic] and time.monotonic() < deadline:
                time.sleep(0.02)

    def note(self, topic: str, cdr: bytes) -> None:
        """Remember the stamp of a frame about to be published on ``topic``."""
        stamps = self.published.get(topic)
        if stamps is not None:
            from tactile_tools.viewers.core import cdr_header
            stamps.add(cdr_header(cdr)[0])

    def finish(self, timeout_s: float = REPORT_TIMEOUT_S) -> tuple[list[str], int]:
        """Once every frame has its label, or the counts have not changed for
        LABELS_SETTLED_S (at most ``timeout_s``): the report lines and the frames without."""
        start = time.monotonic()
        while time.monotonic() - start < timeout_s:
            if all(len(self.labelled[t]) >= len(self.published[t]) for t in self.chains):
                break
            if time.monotonic() - self.changed_at >= LABELS_SETTLED_S:
                break
            time.sleep(0.05)
        lines, missing = [], 0
        for topic, label in self.chains.items():
            n, got = len(self.published[topic]), len(self.labelled[topic])
            missing += n - got
            lines.append(f'end to end: {label} has a label for {got} of the {n} frames '
                         f'published on {topic}' + (f', {n - got} without one' if n > got else ''))
        return lines, missing


class Player:
    """Publishers for the selected connections of an open bag, and the timed publish loop."""

    def __init__(self, node, reader, topics: list[str] | None, remap: dict[str, str],
                 keep_all: bool = False):
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        from tactile_common.ros.middleware.fastdds import publisher_event_callbacks
        from tactile_common.ros.qos import LATCHED_QOS, PUBLISHER_QOS

        # keep_all (--rate 0): queue every unacknowledged sample instead of overwriting it.
        stream_qos = (QoSProfile(history=HistoryPolicy.KEEP_ALL,
                                 reliability=ReliabilityPolicy.RELIABLE)
                      if keep_all else PUBLISHER_QOS)

        recorded = {c.topic for c in reader.connections}
        if topics:
            unknown = sorted(set(topics) - recorded)
            if unknown:
                raise UsageError(f'{" ".join(unknown)} not in the bag; it has '
                                 f'{" ".join(sorted(recorded))}')
        unused = sorted(set(remap) - recorded)
        if unused:
            raise UsageError(f'--remap source {" ".join(unused)} not in the bag')
        self.reader = reader
        self.keep_all = keep_all
        self.connections = [c for c in reader.connections if not topics or c.topic in topics]
        self.publishers = {}      # output topic -> publisher
        self._by_conn = {}        # connection id -> publisher
        types = {}
        for conn in self.connections:
            out = remap.get(conn.topic, conn.topic)
            if types.setdefault(out, conn.msgtype) != conn.msgtype:
                raise UsageError(f'{out} would carry two types, {types[out]} and {conn.msgtype}')
            if out not in self.publishers:
                qos = LATCHED_QOS if is_latched(conn) else stream_qos
                self.publishers[out] = node.create_publisher(
                    message_class(conn.msgtype), out, qos,
                    event_callbacks=publisher_event_callbacks())
            self._by_conn[conn.id] = self.publishers[out]
        self.counts = {out: 0 for out in self.publishers}
        self.latched = {remap.get(c.topic, c.topic) for c in self.connections if is_latched(c)}
        self.on_publish = None    # (output topic, CDR bytes) -> None, before each publish

    def wait_for_subscribers(self, timeout_s: float, stop=(False,)) -> list[str]:
        """Wait until every output topic has a subscriber; return those that have none."""
        deadline = time.monotonic() + timeout_s
        while True:
            lonely = [t for t, p in self.publishers.items() if p.get_subscription_count() == 0]
            if not lonely or time.monotonic() >= deadline or stop:
                return lonely
            time.sleep(0.02)

    def wait_acked(self, timeout_s: float) -> list[str]:
        """Wait until every reliable subscriber acknowledged every message (at most
        ``timeout_s`` in all); return the topics whose subscribers did not."""
        from rclpy.duration import Duration

        deadline = time.monotonic() + timeout_s
        missing = []
        for topic, pub in self.publishers.items():
            left = max(0.0, deadline - time.monotonic())
            if not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                missing.append(topic)
        return missing

    def _publish(self, pub, data: bytes, stop: list[bool]) -> None:
        """Publish; when a keep-all history is full (Fast DDS refuses the sample after blocking
        100 ms), retry until the subscribers catch up, for at most STALL_TIMEOUT_S."""
        from tactile_common.ros.middleware.fastdds import publish_waiting

        if not self.keep_all:
            pub.publish(data)
        elif not publish_waiting(pub, data, STALL_TIMEOUT_S, stop=lambda: bool(stop)):
            if stop:
                raise KeyboardInterrupt
            raise NotAcked(f'subscribers of {pub.topic_name} stopped acknowledging '
                           f'for {STALL_TIMEOUT_S:g} s')

    def play_once(self, rate: float, stop: list[bool]) -> int:
        """Publish every selected message once; returns how many were published."""
        start_wall, start_bag, n = time.monotonic(), None, 0
        for conn, t_ns, data in self.reader.messages(connections=self.connections):
            if stop:
                break
            if rate > 0:
                start_bag = t_ns if start_bag is None else start_bag
                target = start_wall + (t_ns - start_bag) / 1e9 / rate
                while not stop and (wait := target - time.monotonic()) > 0:
                    time.sleep(min(wait, 0.1))
                if stop:
                    break
            pub = self._by_conn[conn.id]
            data = bytes(data)
            if self.on_publish is not None:
                self.on_publish(pub.topic_name, data)
            self._publish(pub, data, stop)
            self.counts[pub.topic_name] += 1
            n += 1
        return n


def main(argv: list[str] | None = None) -> int:
    # first of all, so a Ctrl-C while opening the bag or importing rclpy is not lost
    with StopRequest() as stop:
        return _replay(sys.argv if argv is None else argv, stop)


def _replay(argv: list[str], stop: StopRequest) -> int:
    own, ros_args = split_ros_args(argv)
    args = parse_args(own)
    try:
        reader = open_bag(args.bag)
    except UsageError as exc:
        say(f'replay: error: {exc}')
        return 2

    if stop:
        return 0
    with ros_context(argv[:1] + ros_args):
        try:
            return _play(reader, args, tool_node('tactile_replay'), stop)
        finally:
            reader.close()


def _play(reader, args, node, stop: StopRequest) -> int:
    code = 0
    report = e2e = spinner = None
    try:
        player = Player(node, reader, args.topics, args.remap, keep_all=args.rate == 0)
        if args.wait_subscribers > 0:
            lonely = player.wait_for_subscribers(args.wait_subscribers, stop)
            if lonely and not stop:
                say(f'replay: warning: no subscriber on {" ".join(lonely)} after '
                    f'{args.wait_subscribers:g} s, publishing anyway')
        streams = [t for t, p in player.publishers.items() if t not in player.latched]
        if not args.no_loss_report:
            # a subscriber's other endpoints (its label publisher) are discovered a moment after
            # the subscription itself: let the graph settle before choosing what to report on
            from tactile_tools.graph_snapshot import wait_settled
            wait_settled(node, time.sleep, settle_s=0.5, deadline_s=2.0, participant_count=None)
            if any(best_effort_subscribers(node, t) for t in streams):
                report = LossReport(node, streams)
            e2e = EndToEnd(node, streams)
            if not e2e.chains:
                e2e = None
            if report is not None or e2e is not None:
                spinner = Spinner(node)
            if report is not None:
                report.take_baseline()
            if e2e is not None:
                e2e.wait_matched()
                player.on_publish = e2e.note
        t0 = time.monotonic()
        total = 0
        while not stop:
            total += player.play_once(args.rate, stop)
            if not args.loop:
                break
        elapsed = time.monotonic() - t0
        summary = ', '.join(f'{t}: {n}' for t, n in player.counts.items())
        say(f'replay: published {total} messages in {elapsed:.3f} s ({summary})')
        # reliable subscribers must have everything before the publishers (and the unacknowledged
        # samples in their histories) vanish with this process
        not_acked = player.wait_acked(args.ack_timeout)
        if not_acked:
            raise NotAcked(f'reliable subscribers of {" ".join(not_acked)} did not acknowledge '
                           f'every message within --ack-timeout {args.ack_timeout:g} s: they may '
                           'have lost the unacknowledged tail')
        lost = 0
        if report is not None:
            lines, lost = report.finish(player.counts)
            for line in lines:
                say(f'replay: {line}')
            if lost:
                say('replay: for a lossless replay use --rate 0 with reliable keep-all '
                    'subscribers (e.g. compressor_node --ros-args -p reliable_input:=true)')
        if e2e is not None:
            lines, missing = e2e.finish()
            for line in lines:
                say(f'replay: {line}')
            lost += missing
        if lost and not stop:
            if args.allow_loss:
                say('replay: warning: frames were lost on the way (see above; allowed)')
            else:
                say(f'replay: error: frames were lost on the way (see above); exit {EXIT_LOST} '
                    '(--allow-loss: only warn)')
                code = EXIT_LOST
    except UsageError as exc:
        say(f'replay: error: {exc}')
        code = 2
    except NotAcked as exc:
        say(f'replay: error: {exc}')
        code = EXIT_NOT_ACKED
    except KeyboardInterrupt:
        pass
    finally:
        if spinner is not None:
            spinner.close()
        node.destroy_node()
    return code


if __name__ == '__main__':
    sys.exit(main())
