"""``tactile view --web``: an aiohttp server with one small page and one WebSocket.

``GET /`` is the page (static/index.html, plain JS and canvas); ``GET /ws`` pushes one JSON
message per tick: both heat maps as base64 RGB (colour-mapped here, by the same code the Foxglove
heat-map channels use) and the numbers of :func:`tactile_tools.viewers.core.stats`. A client
still busy with the previous message skips a tick instead of slowing the others.
"""

from __future__ import annotations

import asyncio
import base64
import json
from importlib.resources import files

from aiohttp import WSMsgType, web

PAGE = files('tactile_tools.viewers') / 'static' / 'index.html'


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
