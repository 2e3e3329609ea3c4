"""The live page's WebSocket (``tactile view --web``) serves only its own page: a script on any
other site open in the same browser (another Origin), or reaching the server through a foreign
host name (DNS rebinding), is refused; the page itself and non-browser clients still connect."""

from __future__ import annotations

import asyncio

import aiohttp
import pytest

from tactile_tools.viewers.web import WebSink

pytestmark = pytest.mark.pure


async def _handshake(port: int, headers: dict) -> int:
    """The HTTP status of a WebSocket handshake on /ws (101 = accepted)."""
    async with aiohttp.ClientSession() as session:
        try:
            async with session.ws_connect(f'http://127.0.0.1:{port}/ws', headers=headers):
                return 101
        except aiohttp.WSServerHandshakeError as exc:
            return exc.status


def handshakes(cases: dict) -> dict:
    async def run():
        sink = WebSink('127.0.0.1', 0)
        port = await sink.start()
        try:
            return {name: await _handshake(port, {k: v.format(port=port) for k, v in h.items()})
                    for name, h in cases.items()}
        finally:
            await sink.close()
    return asyncio.run(run())


def test_only_the_pages_own_origin_may_open_the_websocket():
    got = handshakes({
        'own page': {'Origin': 'http://127.0.0.1:{port}'},
        'own page as localhost': {'Origin': 'http://localhost:{port}', 'Host': 'localhost:{port}'},
        'no Origin (a script, not a browser)': {},
        'another site': {'Origin': 'https://evil.example'},
        'another port on this host': {'Origin': 'http://127.0.0.1:1'},
        'null origin (a sandboxed frame)': {'Origin': 'null'},
        'DNS rebinding': {'Origin': 'http://evil.example:{port}', 'Host': 'evil.example:{port}'},
    })
    assert got == {'own page': 101, 'own page as localhost': 101,
                   'no Origin (a script, not a browser)': 101, 'another site': 403,
                   'another port on this host': 403, 'null origin (a sandboxed frame)': 403,
                   'DNS rebinding': 403}, got
