"""``tactile view --web``: an aiohttp server with one small page and one WebSocket.

``GET /`` is the page (static/index.html, plain JS and canvas); ``GET /ws`` pushes one JSON
message per tick: both heat maps as base64 RGB (colour-mapped here, by the same code the Foxglove
heat-map channels use) and the numbers of :func:`tactile_tools.viewers.core.stats`. A client
still busy with the previous message skips a tick instead of slowing the others.

Only the page itself may open ``/ws``: a browser sends every WebSocket handshake with the
``Origin`` of the page that asks, so a handshake whose Origin is not this server as the browser
addressed it (``http://<Host header>``) is refused with 403 (any other site open in the same
browser could otherwise read the live skin), and so is a ``Host`` that names another machine
while the server listens on loopback only (DNS rebinding). Clients that are not browsers send no
Origin and are served as before.
"""

from __future__ import annotations

import asyncio
import base64
import ipaddress
import json
import sys
from importlib.resources import files

from aiohttp import WSMsgType, web

PAGE = files('tactile_tools.viewers') / 'static' / 'index.html'
#: Names a browser on this machine uses for a server that listens on loopback only.
LOOPBACK_NAMES = ('localhost', '127.0.0.1', '::1')


def _hostname(host: str) -> str:
    """``'127.0.0.1:8080'`` / ``'[::1]:8080'`` / ``'localhost'`` -> the name without the port."""
    if host.startswith('['):
        return host[1:].partition(']')[0]
    return host.rpartition(':')[0] if host.count(':') == 1 else host


def _is_loopback(name: str) -> bool:
    if name == 'localhost':
        return True
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        return False


def refusal(bind_host: str, host: str | None, origin: str | None,
            scheme: str = 'http') -> str | None:
    """Why a WebSocket handshake must be refused, or None to accept it.

    ``bind_host``: the address the server listens on; ``host`` / ``origin``: the request's
    ``Host`` and ``Origin`` headers. A browser always sends Origin; it must be this server as
    the browser addressed it (``scheme://host``). On a loopback-only server the Host must be a
    loopback name too (a foreign name that resolves to 127.0.0.1 is DNS rebinding)."""
    host = host or ''
    if _is_loopback(bind_host) and not _is_loopback(_hostname(host)):
        return f'Host {host!r} is not this machine (the server listens on {bind_host} only)'
    if origin is not None and origin != f'{scheme}://{host}':
        return f'Origin {origin!r} is not this page ({scheme}://{host})'
    return None


def payload(images: dict, stats: dict, vmax: float) -> str:
    """The WebSocket message of one tick (JSON text)."""
    out = dict(stats)
    out['vmax'] = vmax
    out['images'] = {
        kind: {'stamp_ns': stamp, 'height': int(forces.shape[0]), 'width': int(forces.shape[1]),
               'max': float(forces.max()), 'rgb': base64.b64encode(rgb.tobytes()).decode('ascii')}
        for kind, (stamp, forces, rgb) in images.items()}
    return json.dumps(out, separators=(',', ':'))


class WebSink:
    """The page's server. ``await start()``, ``broadcast(text)`` each tick, ``await close()``."""

    def __init__(self, host: str = '127.0.0.1', port: int = 8080):
        self.host, self.port = host, port
        self.clients: dict[web.WebSocketResponse, asyncio.Task | None] = {}
        self.skipped = 0
        self.sent = 0
        self.refused = 0
        self.app = web.Application()
        self.app.add_routes([web.get('/', self._page), web.get('/ws', self._ws)])
        self.runner = web.AppRunner(self.app, access_log=None)

    async def start(self) -> int:
        await self.runner.setup()
        site = web.TCPSite(self.runner, self.host, self.port)
        await site.start()
        self.port = site._server.sockets[0].getsockname()[1]   # the real port when port=0
        return self.port

    async def _page(self, request):
        return web.Response(text=PAGE.read_text(), content_type='text/html')

    async def _ws(self, request):
        why = refusal(self.host, request.host, request.headers.get('Origin'), request.scheme)
        if why is not None:
            self.refused += 1
            print(f'tactile view: refused a WebSocket: {why}', file=sys.stderr, flush=True)
            raise web.HTTPForbidden(text=f'refused: {why}\n')
        ws = web.WebSocketResponse(heartbeat=10.0)
        await ws.prepare(request)
        self.clients[ws] = None
        try:
            async for msg in ws:           # the page sends nothing; this waits for close
                if msg.type == WSMsgType.ERROR:
                    break
        finally:
            self.clients.pop(ws, None)
        return ws

    def broadcast(self, text: str) -> None:
        for ws, task in list(self.clients.items()):
            if ws.closed:
                continue
            if task is not None and not task.done():
                self.skipped += 1          # slow client: drop this tick for it
                continue
            task = asyncio.ensure_future(ws.send_str(text))
            # a client gone mid-send is dropped by _ws; retrieve the error so asyncio stays quiet
            task.add_done_callback(lambda t: t.cancelled() or t.exception())
            self.clients[ws] = task
            self.sent += 1

    async def close(self) -> None:
        for ws in list(self.clients):
            await ws.close()
        await self.runner.cleanup()
