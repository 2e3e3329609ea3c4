"""``replay``: publish the messages of a rosbag2 bag onto their topics, like ``ros2 bag play``.

    replay BAG [--rate R] [--topics /a ...] [--remap /src:=/dst ...] [--loop]
               [--wait-subscribers S]

Each message's recorded CDR bytes are published unchanged (no deserialization) at the recorded
timing scaled by ``--rate``. ``--rate 0`` publishes back to back through keep-all publishers,
so reliable keep-all subscribers get every message (the reliable protocol queues what they have
not acknowledged); keep-last subscribers may drop under that load. Publishers are reliable;
topics whose recorded publishers were all transient local (the measurement spec) are
re-published latched. ``--remap`` streams a generated dataset bag into the live graph, e.g.
``--remap /dataset/r64/image:=/tactile/image /dataset/label:=/tactile/true_label``.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

from tactile_common.tools.record import UsageError, message_class

#: Final wait for reliable subscribers' acknowledgements (Fast DDS heartbeats every 3 s).
ACK_TIMEOUT_S = 5.0
#: --rate 0: give up when a full keep-all history has not drained for this long.
STALL_TIMEOUT_S = 10.0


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
    args = p.parse_args(argv)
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
                         f'`tactile record`, run `tactile record --recover {path} -o FIXED_BAG`') from None
    return reader


def is_latched(connection) -> bool:
    """Whether every recorded publisher of ``connection`` offered transient local durability."""
    from rosbags.interfaces import QosDurability

    offers = connection.ext.offered_qos_profiles
    return bool(offers) and all(q.durability == QosDurability.TRANSIENT_LOCAL for q in offers)


class Player:
    """Publishers for the selected connections of an open bag, and the timed publish loop."""

    def __init__(self, node, reader, topics: list[str] | None, remap: dict[str, str],
                 keep_all: bool = False):
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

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
                self.publishers[out] = node.create_publisher(message_class(conn.msgtype), out, qos)
            self._by_conn[conn.id] = self.publishers[out]
        self.counts = {out: 0 for out in self.publishers}

    def wait_for_subscribers(self, timeout_s: float) -> list[str]:
        """Wait until every output topic has a subscriber; return those that have none."""
        deadline = time.monotonic() + timeout_s
        while True:
            lonely = [t for t, p in self.publishers.items() if p.get_subscription_count() == 0]
            if not lonely or time.monotonic() >= deadline:
                return lonely
            time.sleep(0.02)

    def wait_acked(self) -> None:
        from rclpy.duration import Duration

        for pub in self.publishers.values():
            pub.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))

    def _publish(self, pub, data: bytes, stop: list[bool]) -> None:
        """Publish; when a keep-all history is full (Fast DDS refuses the sample after blocking
        100 ms), retry until the subscribers catch up, for at most STALL_TIMEOUT_S."""
        from rclpy.impl.implementation_singleton import rclpy_implementation

        deadline = None
        while True:
            try:
                pub.publish(data)
                return
            except rclpy_implementation.RCLError:
                if not self.keep_all:
                    raise
                deadline = deadline or time.monotonic() + STALL_TIMEOUT_S
                if stop[0] or time.monotonic() > deadline:
                    raise UsageError(f'subscribers of {pub.topic_name} stopped acknowledging '
                                     f'for {STALL_TIMEOUT_S:g} s') from None
                time.sleep(0.001)

    def play_once(self, rate: float, stop: list[bool]) -> int:
        """Publish every selected message once; returns how many were published."""
        start_wall, start_bag, n = time.monotonic(), None, 0
        for conn, t_ns, data in self.reader.messages(connections=self.connections):
            if stop[0]:
                break
            if rate > 0:
                start_bag = t_ns if start_bag is None else start_bag
                target = start_wall + (t_ns - start_bag) / 1e9 / rate
                while not stop[0] and (wait := target - time.monotonic()) > 0:
                    time.sleep(min(wait, 0.1))
                if stop[0]:
                    break
            pub = self._by_conn[conn.id]
            self._publish(pub, bytes(data), stop)
            self.counts[pub.topic_name] += 1
            n += 1
        return n


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv if argv is None else argv
    own, ros_args = split_ros_args(argv)
    args = parse_args(own)
    try:
        reader = open_bag(args.bag)
    except UsageError as exc:
        print(f'replay: error: {exc}', file=sys.stderr)
        return 2

    from tactile_common.ros.env import apply_ros_defaults
    apply_ros_defaults()
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    stop = [False]

    def handler(signum, frame):
        stop[0] = True
    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    rclpy.init(args=argv[:1] + ros_args, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('tactile_replay', enable_rosout=False,
                             start_parameter_services=False)
    code = 0
    try:
        player = Player(node, reader, args.topics, args.remap, keep_all=args.rate == 0)
        if args.wait_subscribers > 0:
            lonely = player.wait_for_subscribers(args.wait_subscribers)
            if lonely:
                print(f'replay: warning: no subscriber on {" ".join(lonely)} after '
                      f'{args.wait_subscribers:g} s, publishing anyway', file=sys.stderr)
        t0 = time.monotonic()
        total = 0
        while not stop[0]:
            total += player.play_once(args.rate, stop)
            if not args.loop:
                break
        player.wait_acked()  # let reliable subscribers receive the tail before we vanish
        elapsed = time.monotonic() - t0
        summary = ', '.join(f'{t}: {n}' for t, n in player.counts.items())
        print(f'replay: published {total} messages in {elapsed:.3f} s ({summary})',
              file=sys.stderr)
    except UsageError as exc:
        print(f'replay: error: {exc}', file=sys.stderr)
        code = 2
    finally:
        reader.close()
        node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
