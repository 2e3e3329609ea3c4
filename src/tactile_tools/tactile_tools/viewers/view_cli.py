"""``tactile view``: live viewers of the running graph.

    tactile view --web                  browser page on http://127.0.0.1:8080/
    tactile view --foxglove             Foxglove WebSocket server on ws://127.0.0.1:8765
    tactile view --web --foxglove       both, from one subscriber
    tactile view --web --host 0.0.0.0   another address only when asked for

Both read one ROS node (best-effort raw subscriptions, images decoded only when drawn) and send
a decimated stream (``--fps``, default 30) so watching costs the 1 kHz graph little. The graph's
namespace and remaps come after ``--ros-args`` as for any node.
"""

from __future__ import annotations

import argparse
import asyncio
import signal
import sys
import time

from tactile_common.ros.session import StopRequest

DEFAULT_WEB_PORT = 8080
DEFAULT_FOXGLOVE_PORT = 8765


def parse_args(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog='tactile view', description=__doc__.split('\n\n')[0],
                                epilog='Ports 0 pick a free port; the URLs are printed on stdout.')
    p.add_argument('--web', action='store_true', help='serve the browser page')
    p.add_argument('--foxglove', action='store_true', help='serve the Foxglove WebSocket protocol')
    p.add_argument('--host', default='127.0.0.1',
                   help='address to bind (default 127.0.0.1: this machine only)')
    p.add_argument('--port', type=int, default=DEFAULT_WEB_PORT,
                   help=f'web page port (default {DEFAULT_WEB_PORT})')
    p.add_argument('--foxglove-port', type=int, default=DEFAULT_FOXGLOVE_PORT,
                   help=f'Foxglove WebSocket port (default {DEFAULT_FOXGLOVE_PORT})')
    p.add_argument('--fps', type=float, default=30.0,
                   help='updates per second sent to viewers (default 30)')
    p.add_argument('--vmax', type=float, default=0.02,
                   help='heat map scale 0..VMAX newtons (default 0.02, the skin saturation); '
                        '0 = each frame min..max')
    p.add_argument('--duration', type=float, metavar='S', help='exit after S seconds')
    args = p.parse_args(argv)
    if not (args.web or args.foxglove):
        p.error('choose --web and/or --foxglove')
    if not 0 < args.fps <= 200:
        p.error(f'--fps must be in (0, 200], got {args.fps}')
    for name in ('port', 'foxglove_port'):
        if not 0 <= getattr(args, name) <= 65535:
            p.error(f'--{name.replace("_", "-")} must be 0..65535')
    return args


async def serve(args, ros_args, stop: asyncio.Event) -> int:
    from tactile_tools.viewers.core import Decimator, Renderer, ViewerState, stats
    from tactile_tools.viewers.source import RosThread, decode_image

    state = ViewerState()
    ros = RosThread(state, ros_args)
    ros.start()
    renderer = Renderer(decode_image, args.vmax)
    fox = web_sink = None
    try:
        if args.foxglove:
            from tactile_tools.viewers.foxglove_bridge import FoxgloveSink
            ns = _namespace(ros_args)
            fox = FoxgloveSink(args.host, args.foxglove_port, namespace=ns)
            print(f'foxglove: ws://{args.host}:{fox.port}', flush=True)
        if args.web:
            from tactile_tools.viewers.web import WebSink, payload
            web_sink = WebSink(args.host, args.port)
            port = await web_sink.start()
            print(f'web: http://{args.host}:{port}/', flush=True)
        decimator = Decimator(args.fps)
        started = time.monotonic()
        while not stop.is_set():
            now = time.monotonic()
            if args.duration is not None and now - started >= args.duration:
                break
            if decimator.due(now):
                frame = state.frame(time.time())
                images = renderer.images(frame)
                numbers = stats(frame)
                if fox is not None:
                    fox.publish(frame, images, numbers)
                if web_sink is not None and web_sink.clients:
                    web_sink.broadcast(payload(images, numbers, args.vmax))
            await asyncio.sleep(max(0.0, min(decimator.next_t - time.monotonic(), 0.05)))
        return 0
    finally:
        if web_sink is not None:
            await web_sink.close()
        if fox is not None:
            fox.close()
        ros.stop()


def _namespace(ros_args: list[str]) -> str:
    """The ``__ns`` remap among the ROS arguments ('' if none): Foxglove topics get it too."""
    for a in ros_args:
        if a.startswith('__ns:='):
            return a.split(':=', 1)[1]
    return ''


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv if argv is None else argv
    if '--ros-args' in argv:
        i = argv.index('--ros-args')
        own, ros_args = argv[1:i], argv[i:]
    else:
        own, ros_args = argv[1:], []
    # a Ctrl-C before the event loop takes the signals over is not lost
    with StopRequest() as early:
        args = parse_args(own)

        async def run():
            stop = asyncio.Event()
            loop = asyncio.get_running_loop()
            for sig in (signal.SIGINT, signal.SIGTERM):
                loop.add_signal_handler(sig, stop.set)
            if early:
                return 0
            return await serve(args, [argv[0], *ros_args], stop)
        try:
            return asyncio.run(run())
        except OSError as exc:              # port in use, address not available
            print(f'tactile view: error: {exc}', file=sys.stderr)
            return 2


if __name__ == '__main__':
    sys.exit(main())
