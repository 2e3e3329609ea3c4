"""``inspect``: look at the live graph without ros2cli (which is not on PyPI).

    inspect list [--wait S]
    inspect echo TOPIC [--count N] [--timeout S]
    inspect hz TOPIC [--window S] [--duration S] [--timeout S]
    inspect view [--image T] [--label T] [--truth T] [--once] [--vmax F] [--plain] [--timeout S]

``echo`` prints one compact line per message (Image: stamp, frame, encoding, shape, min/max/sum;
Header labels: stamp and class id; String: the text; DiagnosticArray: names and key=values).
``hz`` subscribes best effort (sensor-data QoS, like ``ros2 topic hz``) and prints the rate over
the last ``--window`` seconds once a second. ``view`` draws the live tactile image as a terminal
heat map next to the predicted and the true label.
"""

from __future__ import annotations

import argparse
import math
import shutil
import signal
import sys
import time
from collections import OrderedDict, deque

from tactile_common.tools.record import UsageError, message_class, subscription_qos

#: Own-node topics hidden from ``list`` unless --all.
OWN_TOPICS = ('/rosout', '/parameter_events')


def _stamp(header) -> str:
    return f'{int(header.stamp.sec)}.{int(header.stamp.nanosec):09d}'


def summarize(msg) -> str:
    """One human-readable line for a message (tactile types in detail, others abbreviated)."""
    name = type(msg).__name__
    if name == 'Image':
        text = (f'stamp={_stamp(msg.header)} frame_id={msg.header.frame_id} '
                f'encoding={msg.encoding} shape={msg.height}x{msg.width}')
        if msg.encoding == '32FC1' and len(msg.data) == 4 * msg.height * msg.width:
            import numpy as np
            a = np.frombuffer(msg.data, dtype='<f4')
            if a.size:
                text += f' min={a.min():.6g} max={a.max():.6g} sum={a.sum(dtype=np.float64):.6g}'
        return text
    if name == 'Header':
        return f'stamp={_stamp(msg)} class={msg.frame_id}'
    if name == 'String':
        return msg.data
    if name == 'PoseStamped':
        p, q = msg.pose.position, msg.pose.orientation
        yaw = math.degrees(2.0 * math.atan2(q.z, q.w))
        return (f'stamp={_stamp(msg.header)} frame_id={msg.header.frame_id} '
                f'x={p.x * 1e3:.3f}mm y={p.y * 1e3:.3f}mm yaw={yaw:.2f}deg')
    if name == 'DiagnosticArray':
        parts = []
        for st in msg.status:
            level = st.level if isinstance(st.level, int) else int.from_bytes(st.level, 'little')
            kv = ' '.join(f'{v.key}={v.value}' for v in st.values)
            parts.append(f'{st.name} [{level}] {st.message} {kv}'.rstrip())
        return f'stamp={_stamp(msg.header)} ' + ' | '.join(parts)
    text = repr(msg)
    return text if len(text) <= 200 else text[:197] + '...'


def wait_for_topic(node, executor, topic: str, timeout_s: float, stop) -> str:
    """The type name of ``topic`` once it has a publisher; raises UsageError after timeout."""
    deadline = time.monotonic() + timeout_s
    while not stop[0]:
        types = dict(node.get_topic_names_and_types()).get(topic)
        if types and node.count_publishers(topic) > 0:
            if len(types) != 1:
                raise UsageError(f'{topic} has several types: {types}')
            return types[0]
        if time.monotonic() >= deadline:
            raise UsageError(f'no publisher on {topic} after {timeout_s:g} s')
        executor.spin_once(timeout_sec=0.05)
    raise KeyboardInterrupt


def topic_table(node) -> list[str]:
    """``name  type  pubs=N subs=M`` lines, sorted by name (this node's own endpoints excluded)."""
    lines = []
    for name, types in sorted(node.get_topic_names_and_types()):
        pubs = node.count_publishers(name)
        subs = node.count_subscribers(name)
        lines.append(f'{name}  {",".join(types)}  publishers={pubs} subscribers={subs}')
    return lines


class RateMeter:
    """Message rate over a sliding time window, from arrival times in ns."""

    def __init__(self, window_s: float):
        self.window_ns = int(window_s * 1e9)
        self.times: deque[int] = deque()

    def add(self, t_ns: int) -> None:
        self.times.append(t_ns)
        while self.times and t_ns - self.times[0] > self.window_ns:
            self.times.popleft()

    def report(self) -> str | None:
        """``average rate: ... Hz`` with period min/max/std, or None with < 2 messages."""
        if len(self.times) < 2:
            return None
        import numpy as np
        dt = np.diff(np.fromiter(self.times, dtype=np.int64)) / 1e9
        return (f'average rate: {1.0 / dt.mean():.3f} Hz  min: {dt.min():.5f} s  '
                f'max: {dt.max():.5f} s  std dev: {dt.std():.5f} s  window: {len(self.times)}')


def render_view(image, predicted: str | None, truth: str | None, stamp: str, *,
                cols: int, rows: int, vmax: float | None, colour: bool) -> list[str]:
    """Heat map lines with a label panel on the right."""
    import numpy as np

    from tactile_common.io.heatmap import HALF_BLOCK, render_heatmap

    panel_w = 28
    heat = render_heatmap(image, max_cols=max(8, cols - panel_w - 2), max_rows=max(4, rows - 1),
                          vmin=0.0 if vmax is not None else None, vmax=vmax, colour=colour)
    verdict = ('' if predicted is None or truth is None
               else ('correct' if predicted == truth else 'WRONG'))
    panel = [f'stamp     {stamp}',
             f'predicted {predicted or "?"}',
             f'true      {truth or "?"}',
             f'          {verdict}',
             f'size      {image.shape[0]}x{image.shape[1]}',
             f'max force {float(np.max(image)):.4g} N',
             f'sum       {float(np.sum(image, dtype=np.float64)):.4g} N']
    width = heat[0].count(HALF_BLOCK) if colour else len(heat[0])  # visible cells per line
    out = []
    for i in range(max(len(heat), len(panel))):
        left = heat[i] if i < len(heat) else ' ' * width
        out.append(left + '  ' + (panel[i] if i < len(panel) else ''))
    return out


def _cmd_list(node, executor, args, stop) -> int:
    # Discovery delivers a participant's endpoints together; wait for the first foreign topic,
    # then until the table stops changing for 0.5 s.
    deadline = time.monotonic() + args.wait
    table, stable_since = None, time.monotonic()
    while not stop[0] and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        new = topic_table(node)
        if new != table:
            table, stable_since = new, time.monotonic()
        foreign = any(not line.startswith(OWN_TOPICS) for line in table)
        if foreign and time.monotonic() - stable_since >= 0.5:
            break
    lines = [ln for ln in table or [] if args.all or not ln.split()[0] in OWN_TOPICS]
    print('\n'.join(lines) if lines else '(no topics)')
    return 0


def _cmd_echo(node, executor, args, stop) -> int:
    type_name = wait_for_topic(node, executor, args.topic, args.timeout, stop)
    profiles = [i.qos_profile for i in node.get_publishers_info_by_topic(args.topic)]
    seen = [0]

    def on_message(msg):
        if args.count is None or seen[0] < args.count:
            seen[0] += 1
            print(summarize(msg), flush=True)
    node.create_subscription(message_class(type_name), args.topic, on_message,
                             subscription_qos(profiles, lossless=False))
    while not stop[0] and (args.count is None or seen[0] < args.count):
        executor.spin_once(timeout_sec=0.1)
    return 0


def _cmd_hz(node, executor, args, stop) -> int:
    from tactile_common.ros.qos import SENSOR_SUBSCRIBER_QOS

    type_name = wait_for_topic(node, executor, args.topic, args.timeout, stop)
    meter = RateMeter(args.window)
    node.create_subscription(message_class(type_name), args.topic,
                             lambda cdr, info: meter.add(info['received_timestamp']),
                             SENSOR_SUBSCRIBER_QOS, raw=True)
    start = time.monotonic()
    next_report = start + 1.0
    while not stop[0]:
        now = time.monotonic()
        if args.duration is not None and now - start >= args.duration:
            break
        if now >= next_report:
            print(meter.report() or 'no new messages', flush=True)
            next_report += 1.0
        executor.spin_once(timeout_sec=min(0.1, max(0.0, next_report - now)))
    print(meter.report() or 'no new messages', flush=True)
    return 0


def _cmd_view(node, executor, args, stop) -> int:
    from sensor_msgs.msg import Image
    from std_msgs.msg import Header

    from tactile_common.ros.conversions import MessageError, image_to_array, stamp_to_ns
    from tactile_common.ros.qos import SENSOR_SUBSCRIBER_QOS

    latest = {}                                    # 'image', 'label', 'truth' -> newest
    labels = {'label': OrderedDict(), 'truth': OrderedDict()}   # stamp ns -> class id

    def on_image(msg):
        latest['image'] = msg

    def on_label(kind):
        def cb(msg):
            store = labels[kind]
            store[stamp_to_ns(msg.stamp)] = msg.frame_id
            latest[kind] = msg.frame_id
            while len(store) > 1000:
                store.popitem(last=False)
        return cb
    node.create_subscription(Image, args.image, on_image, SENSOR_SUBSCRIBER_QOS)
    node.create_subscription(Header, args.label, on_label('label'), SENSOR_SUBSCRIBER_QOS)
    node.create_subscription(Header, args.truth, on_label('truth'), SENSOR_SUBSCRIBER_QOS)

    colour = not args.plain
    deadline = time.monotonic() + args.timeout
    first_image_at = None
    period = 1.0 / args.fps
    next_draw = time.monotonic()
    while not stop[0]:
        executor.spin_once(timeout_sec=0.02)
        msg = latest.get('image')
        now = time.monotonic()
        if msg is None:
            if now >= deadline:
                raise UsageError(f'no image on {args.image} after {args.timeout:g} s')
            continue
        first_image_at = first_image_at or now
        key = stamp_to_ns(msg.header.stamp)
        pred, truth = labels['label'].get(key), labels['truth'].get(key)
        if args.once and (pred is None or truth is None) and now - first_image_at < 2.0:
            continue  # give the classifier and the truth publisher a moment for this stamp
        if not args.once and now < next_draw:
            continue
        next_draw = now + period
        try:
            image = image_to_array(msg)
        except MessageError as exc:
            print(f'inspect: skipping image: {exc}', file=sys.stderr)
            latest.pop('image')
            continue
        size = shutil.get_terminal_size((100, 40))
        lines = render_view(image, pred or latest.get('label'), truth or latest.get('truth'),
                            _stamp(msg.header),
                            cols=size.columns, rows=size.lines, vmax=args.vmax, colour=colour)
        if args.once:
            print('\n'.join(lines), flush=True)
            return 0
        sys.stdout.write('\x1b[H\x1b[J' + '\n'.join(lines) + '\n')
        sys.stdout.flush()
    return 0


def parse_args(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog='inspect',
        description='Look at the live ROS 2 graph (topics, messages, rates, tactile heat map).')
    sub = p.add_subparsers(dest='command', required=True)
    ls = sub.add_parser('list', help='topics, types, publisher and subscriber counts')
    ls.add_argument('--wait', type=float, default=5.0, metavar='S',
                    help='discovery time limit (default 5)')
    ls.add_argument('--all', action='store_true', help='also show /rosout, /parameter_events')
    echo = sub.add_parser('echo', help='print a summary line per message')
    echo.add_argument('topic')
    echo.add_argument('--count', type=int, metavar='N', help='exit after N messages')
    hz = sub.add_parser('hz', help='message rate')
    hz.add_argument('topic')
    hz.add_argument('--window', type=float, default=10.0, metavar='S',
                    help='rate over the last S seconds (default 10)')
    hz.add_argument('--duration', type=float, metavar='S', help='exit after S seconds')
    view = sub.add_parser('view', help='live heat map of the tactile image with labels')
    view.add_argument('--image', default='/tactile/image')
    view.add_argument('--label', default='/tactile/label', help='predicted label topic')
    view.add_argument('--truth', default='/tactile/true_label', help='true label topic')
    view.add_argument('--once', action='store_true', help='print one frame and exit')
    view.add_argument('--vmax', type=float, metavar='N',
                      help='fixed colour scale 0..N newtons (default: per frame min..max)')
    view.add_argument('--plain', action='store_true', help='characters instead of ANSI colour')
    view.add_argument('--fps', type=float, default=10.0, help='refresh rate limit (default 10)')
    for sp in (echo, hz, view):
        sp.add_argument('--timeout', type=float, default=10.0, metavar='S',
                        help='fail if nothing is published within S seconds (default 10)')
    args = p.parse_args(argv)
    for name in ('count', 'window', 'duration', 'timeout', 'wait', 'vmax', 'fps'):
        v = getattr(args, name, None)
        if v is not None and not v > 0:
            p.error(f'--{name} must be > 0, got {v}')
    if not getattr(args, 'topic', '/').startswith('/'):
        p.error(f'topic names must be absolute (start with /): {args.topic}')
    return args


def main(argv: list[str] | None = None) -> int:
    from rclpy.utilities import remove_ros_args

    argv = sys.argv if argv is None else argv
    args = parse_args(remove_ros_args(argv)[1:])

    from tactile_common.ros.env import apply_ros_defaults
    apply_ros_defaults()
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    stop = [False]

    def handler(signum, frame):
        stop[0] = True
    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('tactile_inspect', enable_rosout=False,
                             start_parameter_services=False)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    commands = {'list': _cmd_list, 'echo': _cmd_echo, 'hz': _cmd_hz, 'view': _cmd_view}
    try:
        return commands[args.command](node, executor, args, stop)
    except UsageError as exc:
        print(f'inspect: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 0
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
