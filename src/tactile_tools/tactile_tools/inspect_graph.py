"""``tactile inspect``: look at the live graph without ros2cli (which is not on PyPI).

    tactile inspect list [--settle S] [--wait S] [--all]    topics with their publishers and
                                                             subscribers, nodes
    tactile inspect node list | node info NODE
    tactile inspect topic info TOPIC                         type, every endpoint with its node
                                                             and QoS
    tactile inspect param list NODE | get NODE NAME | set NODE NAME VALUE | describe NODE NAME
    tactile inspect echo TOPIC [--count N] [--truncate N | --full-length | --no-arr | --summary]
    tactile inspect hz TOPIC [--window S] [--duration S]
    tactile inspect view [--image T] [--label T] [--truth T] [--once] [--vmax F] [--colour WHEN]

``list`` waits until discovery is complete (every participant of the domain on this host seen and
the graph quiet, or, with discovery beyond this host, unchanged for ``--settle`` seconds; and
self-consistent; at most ``--wait``) and prints every topic with the nodes publishing and
subscribing it, then the nodes. ``echo`` prints every field (arrays cut to ``--truncate`` items);
``--summary`` gives one line per message for the tactile types. ``hz`` subscribes best effort
(sensor-data QoS, like ``ros2 topic hz``), reports the rate over the last ``--window`` seconds once
a second and ``no message for X s`` once the topic is silent. ``param`` uses the standard
rcl_interfaces parameter services. Colour only when stdout is a terminal (``--colour``).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from collections import OrderedDict

from tactile_common.ros.middleware.fastdds import bound_teardown
from tactile_common.ros.session import StopRequest, ros_context, tool_node
from tactile_tools.graph_snapshot import (
    DEFAULT_SETTLE_S,
    OWN_TOPICS,
    format_graph,
    qos_text,
    wait_settled,
)
from tactile_tools.msg_text import _stamp, summarize, to_text
from tactile_tools.pipes import flush_quietly
from tactile_tools.rate import RateMeter
from tactile_tools.record import UsageError, message_class, subscription_qos

__all__ = ['OWN_TOPICS', 'RateMeter', 'summarize', 'to_text', 'render_view', 'use_colour', 'main']


def use_colour(when: str, stream) -> bool:
    """``'always'``, ``'never'``, or ``'auto'``: colour only if ``stream`` is a terminal."""
    if when == 'auto':
        return bool(getattr(stream, 'isatty', lambda: False)())
    return when == 'always'


def wait_for_topic(node, executor, topic: str, timeout_s: float, stop) -> str:
    """The type name of ``topic`` once it has a publisher; raises UsageError after timeout."""
    deadline = time.monotonic() + timeout_s
    while not stop:
        types = dict(node.get_topic_names_and_types()).get(topic)
        if types and node.count_publishers(topic) > 0:
            if len(types) != 1:
                raise UsageError(f'{topic} has several types: {types}')
            return types[0]
        if time.monotonic() >= deadline:
            raise UsageError(f'no publisher on {topic} after {timeout_s:g} s')
        executor.spin_once(timeout_sec=0.05)
    raise KeyboardInterrupt


def render_view(image, predicted: str | None, truth: str | None, stamp: str, *,
                cols: int, rows: int, vmax: float | None, colour: bool) -> list[str]:
    """Heat map lines with a label panel on the right."""
    import numpy as np

    from tactile_tools.io.heatmap import HALF_BLOCK, render_heatmap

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



def _spin(executor):
    return lambda t: executor.spin_once(timeout_sec=t)


def _settled(node, executor, args):
    graph, ok = wait_settled(node, _spin(executor), settle_s=args.settle, deadline_s=args.wait,
                             min_nodes=args.nodes)
    if not ok:
        why = '; '.join(graph.problems) or (f'fewer than {args.nodes} nodes'
                                            if len(graph.nodes) < args.nodes else 'still changing')
        print(f'inspect: warning: discovery had not settled after {args.wait:g} s ({why}); '
              'the listing may be incomplete', file=sys.stderr)
    return graph


def _cmd_list(node, executor, args, stop) -> int:
    print('\n'.join(format_graph(_settled(node, executor, args), show_all=args.all)))
    return 0


def _cmd_node(node, executor, args, stop) -> int:
    graph = _settled(node, executor, args)
    if args.action == 'list':
        print('\n'.join(graph.nodes) if graph.nodes else '(no nodes)')
        return 0
    target = args.name
    if target not in graph.nodes:
        raise UsageError(f'no node {target} (nodes: {", ".join(graph.nodes) or "none"})')
    print(target)
    for title, key in (('publishers', 'publishers'), ('subscribers', 'subscribers')):
        print(f'  {title}:')
        for t in graph.topics:
            if target in getattr(t, key) and (args.all or t.name not in OWN_TOPICS):
                print(f'    {t.name}: {",".join(t.types)}')
    ns, _, name = target.rpartition('/')
    ns = ns or '/'
    print('  services:')
    for srv, types in sorted(node.get_service_names_and_types_by_node(name, ns)):
        print(f'    {srv}: {",".join(types)}')
    return 0


def _cmd_topic(node, executor, args, stop) -> int:
    graph = _settled(node, executor, args)
    t = graph.topic(args.topic)
    if t is None:
        raise UsageError(f'no topic {args.topic} in the graph')
    print(f'topic: {t.name}')
    print(f'type: {",".join(t.types)}')
    me = node.get_fully_qualified_name()
    for title, infos in (('publishers', node.get_publishers_info_by_topic(t.name)),
                         ('subscribers', node.get_subscriptions_info_by_topic(t.name))):
        infos = [i for i in infos
                 if (i.node_namespace.rstrip('/') + '/' + i.node_name) != me]
        print(f'{title}: {len(infos)}')
        for i in sorted(infos, key=lambda i: (i.node_namespace, i.node_name)):
            fqn = i.node_namespace.rstrip('/') + '/' + i.node_name
            print(f'  {fqn}  {qos_text(i.qos_profile)}')
    return 0


def _cmd_param(node, executor, args, stop) -> int:
    from tactile_tools.param_client import ParamClient, describe_line, parse_value, value_of

    client = ParamClient(node, _spin(executor), args.node, args.timeout)
    if args.action == 'list':
        names = client.list()
        for d in client.describe(names):
            print(describe_line(d) if args.describe else d.name)
        return 0
    if args.action == 'describe':
        print(describe_line(client.describe([args.name])[0]))
        return 0
    if args.action == 'get':
        if args.name not in client.list():
            raise UsageError(f'node {args.node} has no parameter {args.name}')
        print(repr(value_of(client.get([args.name])[0])))
        return 0
    ok, reason = client.set(args.name, parse_value(args.value))
    if not ok:
        print(f'inspect: setting {args.name} failed: {reason}', file=sys.stderr)
        return 1
    print(f'set {args.name} = {parse_value(args.value)!r}')
    return 0


def _cmd_echo(node, executor, args, stop) -> int:
    from tactile_common.ros.middleware.fastdds import subscription_event_callbacks

    type_name = wait_for_topic(node, executor, args.topic, args.timeout, stop)
    profiles = [i.qos_profile for i in node.get_publishers_info_by_topic(args.topic)]
    seen = [0]
    max_items = None if args.full_length else args.truncate

    def on_message(msg):
        if args.count is None or seen[0] < args.count:
            seen[0] += 1
            text = (summarize(msg) if args.summary
                    else to_text(msg, max_items=max_items, no_arr=args.no_arr) + '\n---')
            print(text, flush=True)

    node.create_subscription(message_class(type_name), args.topic, on_message,
                             subscription_qos(profiles, lossless=False),
                             event_callbacks=subscription_event_callbacks())
    while not stop and (args.count is None or seen[0] < args.count):
        executor.spin_once(timeout_sec=0.1)
    return 0


def _cmd_hz(node, executor, args, stop) -> int:
    from tactile_common.ros.middleware.fastdds import subscription_event_callbacks
    from tactile_common.ros.qos import SENSOR_SUBSCRIBER_QOS

    type_name = wait_for_topic(node, executor, args.topic, args.timeout, stop)
    meter = RateMeter(args.window, silence_s=args.silence)
    # DDS receive stamps (system clock) time the arrivals; the same clock tells silence.
    node.create_subscription(message_class(type_name), args.topic,
                             lambda cdr, info: meter.add(info['received_timestamp']),
                             SENSOR_SUBSCRIBER_QOS, raw=True,
                             event_callbacks=subscription_event_callbacks())
    start = time.monotonic()
    next_report = start + 1.0
    while not stop:
        now = time.monotonic()
        if args.duration is not None and now - start >= args.duration:
            break
        if now >= next_report:
            print(meter.report(time.time_ns()), flush=True)
            next_report += 1.0
        executor.spin_once(timeout_sec=min(0.1, max(0.0, next_report - now)))
    print(meter.report(time.time_ns()), flush=True)
    return 0


def _cmd_view(node, executor, args, stop) -> int:
    from sensor_msgs.msg import Image
    from std_msgs.msg import Header

    from tactile_common.ros.conversions import MessageError, image_to_array, stamp_to_ns
    from tactile_common.ros.middleware.fastdds import subscription_event_callbacks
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

    for topic, msg_type, cb in ((args.image, Image, on_image),
                                (args.label, Header, on_label('label')),
                                (args.truth, Header, on_label('truth'))):
        node.create_subscription(msg_type, topic, cb, SENSOR_SUBSCRIBER_QOS,
                                 event_callbacks=subscription_event_callbacks())

    colour = use_colour(args.colour, sys.stdout)
    deadline = time.monotonic() + args.timeout
    first_image_at = None
    period = 1.0 / args.fps
    next_draw = time.monotonic()
    while not stop:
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
        sys.stdout.write(('\x1b[H\x1b[J' if colour else '') + '\n'.join(lines) + '\n')
        sys.stdout.flush()
    return 0


def _graph_flags(sp) -> None:
    sp.add_argument('--settle', type=float, default=DEFAULT_SETTLE_S, metavar='S',
                    help='discovery is complete once every participant this host runs in the '
                         'domain is seen and the graph is quiet (localhost discovery), else when '
                         f'the graph is unchanged for S seconds (default {DEFAULT_SETTLE_S:g}: '
                         'longer than the ~3 s stall Fast DDS discovery sometimes has)')
    sp.add_argument('--wait', type=float, default=15.0, metavar='S',
                    help='give up waiting for discovery after S seconds (default 15)')
    sp.add_argument('--nodes', type=int, default=0, metavar='N',
                    help='also wait until at least N other nodes are seen')
    sp.add_argument('--all', action='store_true', help='also show /rosout, /parameter_events')


def parse_args(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog='tactile inspect',
        description='Look at the live ROS 2 graph: topics, nodes, QoS, parameters, messages, '
                    'rates, the tactile heat map.')
    sub = p.add_subparsers(dest='command', required=True)
    ls = sub.add_parser('list',
                        help='every topic with its publishers and subscribers, and the nodes')
    _graph_flags(ls)
    nd = sub.add_parser('node', help='node list | node info NODE')
    nd_sub = nd.add_subparsers(dest='action', required=True)
    _graph_flags(nd_sub.add_parser('list', help='fully qualified node names'))
    ni = nd_sub.add_parser('info', help="a node's publishers, subscribers and services")
    ni.add_argument('name', help='fully qualified node name, e.g. /compressor_node')
    _graph_flags(ni)
    tp = sub.add_parser('topic', help='topic info TOPIC: type, endpoints, QoS of every endpoint')
    tp_sub = tp.add_subparsers(dest='action', required=True)
    ti = tp_sub.add_parser('info', help='type and every endpoint with its node and QoS')
    ti.add_argument('topic')
    _graph_flags(ti)
    pa = sub.add_parser('param', help='list / describe / get / set parameters of a node')
    pa_sub = pa.add_subparsers(dest='action', required=True)
    pl = pa_sub.add_parser('list', help="a node's parameter names")
    pl.add_argument('node')
    pl.add_argument('--describe', action='store_true', help='with type, range and description')
    pd = pa_sub.add_parser('describe', help="one parameter's type, range and description")
    pg = pa_sub.add_parser('get', help="one parameter's value")
    ps = pa_sub.add_parser('set', help='set a parameter (YAML value: 3, 0.5, true, [1, 2], text)')
    for sp in (pd, pg, ps):
        sp.add_argument('node')
        sp.add_argument('name')
    ps.add_argument('value')
    for sp in (pl, pd, pg, ps):
        sp.add_argument('--timeout', type=float, default=10.0, metavar='S',
                        help='fail if the node does not answer within S seconds (default 10)')
    echo = sub.add_parser('echo', help='print every field of each message')
    echo.add_argument('topic')
    echo.add_argument('--count', type=int, metavar='N', help='exit after N messages')
    echo.add_argument('--truncate', type=int, default=16, metavar='N',
                      help='show the first N items of long arrays (default 16)')
    echo.add_argument('--full-length', action='store_true', help='show arrays in full')
    echo.add_argument('--no-arr', action='store_true', help='arrays as type and length only')
    echo.add_argument('--summary', action='store_true',
                      help='one line per message (tactile types: stamp, shape, min/max/sum, class)')
    hz = sub.add_parser('hz', help='message rate; says when the topic goes silent')
    hz.add_argument('topic')
    hz.add_argument('--window', type=float, default=10.0, metavar='S',
                    help='rate over the last S seconds (default 10)')
    hz.add_argument('--silence', type=float, default=1.0, metavar='S',
                    help='silent after S seconds (or 3 periods) without a message (default 1)')
    hz.add_argument('--duration', type=float, metavar='S', help='exit after S seconds')
    view = sub.add_parser('view', help='live heat map of the tactile image with labels')
    view.add_argument('--image', default='/tactile/image')
    view.add_argument('--label', default='/tactile/label', help='predicted label topic')
    view.add_argument('--truth', default='/tactile/true_label', help='true label topic')
    view.add_argument('--once', action='store_true', help='print one frame and exit')
    view.add_argument('--vmax', type=float, metavar='N',
                      help='fixed colour scale 0..N newtons (default: per frame min..max)')
    view.add_argument('--colour', '--color', choices=('auto', 'always', 'never'), default='auto',
                      help='ANSI colour: auto = only when stdout is a terminal (default)')
    view.add_argument('--plain', dest='colour', action='store_const', const='never',
                      help='same as --colour never')
    view.add_argument('--fps', type=float, default=10.0, help='refresh rate limit (default 10)')
    for sp in (echo, hz, view):
        sp.add_argument('--timeout', type=float, default=10.0, metavar='S',
                        help='fail if nothing is published within S seconds (default 10)')
    args = p.parse_args(argv)
    for name in ('count', 'window', 'duration', 'timeout', 'wait', 'vmax', 'fps', 'settle',
                 'truncate', 'silence'):
        v = getattr(args, name, None)
        if v is not None and not v > 0:
            p.error(f'--{name} must be > 0, got {v}')
    for name in ('topic', 'node'):
        v = getattr(args, name, None)
        if isinstance(v, str) and not v.startswith('/'):
            p.error(f'{name} names must be absolute (start with /): {v}')
    if getattr(args, 'name', None) and args.command == 'node' and not args.name.startswith('/'):
        p.error(f'node names must be absolute (start with /): {args.name}')
    return args


def main(argv: list[str] | None = None) -> int:
    with StopRequest() as stop:     # first, so a Ctrl-C while rclpy imports is not lost
        return _inspect(sys.argv if argv is None else argv, stop)


def _inspect(argv: list[str], stop: StopRequest) -> int:
    from rclpy.utilities import remove_ros_args

    from tactile_tools.cli.main import allow_fast_exit

    allow_fast_exit()       # inspect only prints: its output is flushed before the exit

    args = parse_args(remove_ros_args(argv)[1:])

    from rclpy.executors import SingleThreadedExecutor

    if stop:
        return 0
    with ros_context(argv):
        return _run_command(args, tool_node('tactile_inspect'), SingleThreadedExecutor(), stop)


def _run_command(args, node, executor, stop: StopRequest) -> int:
    executor.add_node(node)
    commands = {'list': _cmd_list, 'node': _cmd_node, 'topic': _cmd_topic, 'param': _cmd_param,
                'echo': _cmd_echo, 'hz': _cmd_hz, 'view': _cmd_view}
    code = 1
    try:
        code = commands[args.command](node, executor, args, stop)
    except UsageError as exc:
        print(f'inspect: error: {exc}', file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, BrokenPipeError):    # Ctrl-C, or the pipe's reader is gone
        code = 0
    finally:
        flush_quietly()                 # the answer is out before the teardown can hang
        bound_teardown()
        executor.shutdown()
        node.destroy_node()
    return code


if __name__ == '__main__':
    sys.exit(main())
