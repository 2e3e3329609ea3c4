"""What watching costs: the 1 kHz graph with and without ``tactile view --web --foxglove``
connected.

Each run streams frames through simulator -> compressor -> classifier as three processes (the
demo's graph, ``demo.run_processes``) for ``--seconds``. In the "viewer" runs a ``tactile view
--web --foxglove`` process is up and two clients are connected before the stream starts: a
WebSocket client of the page's /ws stream and a Foxglove ws-protocol client subscribed to every
channel (``--browser`` uses headless chromium on the page instead of the /ws client). Runs
alternate without / with viewer, ``--repeats`` times each, and print the frames labelled per
second, the labelled fraction, the viewer's CPU time and how many updates the clients got.

    .venv/bin/python benchmarks/bench_viewers.py                  # 1,000 frames/s, 20 s, 2 x 2 runs
    .venv/bin/python benchmarks/bench_viewers.py --seconds 10 --repeats 1 --browser
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import queue
import shutil
import signal
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

from tactile_common.ros.env import apply_ros_defaults

from benchlib import Recorder, add_out_argument

apply_ros_defaults()

from tactile_bringup import demo  # noqa: E402  (after the ROS defaults)

BIN = Path(sys.executable).parent


def loadavg() -> str:
    return Path('/proc/loadavg').read_text().split(' ')[:3].__str__()


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process (and its reaped children), seconds."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return sum(int(x) for x in fields[11:15]) / os.sysconf('SC_CLK_TCK')


async def _clients(web_url: str | None, fox_url: str, counts: dict, stop: threading.Event):
    import websockets

    async def web():
        async with websockets.connect(web_url.replace('http', 'ws') + 'ws', proxy=None,
                                      max_size=None) as ws:
            counts['web_connected'] = 1
            while not stop.is_set():
                try:
                    await asyncio.wait_for(ws.recv(), 0.5)
                    counts['web'] += 1
                except asyncio.TimeoutError:
                    pass

    async def fox():
        async with websockets.connect(fox_url, subprotocols=['foxglove.sdk.v1'], proxy=None,
                                      max_size=None) as ws:
            subs = 0
            while not stop.is_set():
                try:
                    msg = await asyncio.wait_for(ws.recv(), 0.5)
                except asyncio.TimeoutError:
                    continue
                if isinstance(msg, str):
                    d = json.loads(msg)
                    if d['op'] == 'advertise':
                        new = [{'id': subs + i + 1, 'channelId': c['id']}
                               for i, c in enumerate(d['channels'])]
                        subs += len(new)
                        await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': new}))
                        counts['fox_connected'] = 1
                else:
                    counts['fox'] += 1
                    counts['fox_bytes'] += len(msg)
    await asyncio.gather(*([web()] if web_url else []), fox())


def start_viewer(fps: float):
    proc = subprocess.Popen([str(BIN / 'tactile'), 'view', '--web', '--foxglove', '--port', '0',
                             '--foxglove-port', '0', '--fps', str(fps)],
                            stdout=subprocess.PIPE, text=True)
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [lines.put(ln) for ln in proc.stdout], daemon=True).start()
    urls = {}
    deadline = time.monotonic() + 30
    while len(urls) < 2:
        if time.monotonic() > deadline or proc.poll() is not None:
            raise RuntimeError('tactile view did not start')
        try:
            key, url = lines.get(timeout=0.5).strip().split(': ', 1)
            urls[key] = url
        except queue.Empty:
            pass
    return proc, urls


def start_browser(url: str, stop: threading.Event, counts: dict):
    def run():
        from playwright.sync_api import sync_playwright
        with sync_playwright() as pw:
            b = pw.chromium.launch(executable_path=shutil.which('chromium'), args=[
                '--no-sandbox', '--disable-gpu', '--disable-background-networking',
                '--disable-component-update', '--disable-sync', '--no-first-run'])
            page = b.new_page()
            page.goto(url)
            counts['web_connected'] = 1
            while not stop.is_set():
                page.wait_for_timeout(200)
            counts['web'] = page.evaluate('window.__updates')
            b.close()
    t = threading.Thread(target=run, daemon=True)
    t.start()
    return t


def one_run(args, params, frames, viewer: bool) -> dict:
    proc = None
    stop = threading.Event()
    counts = {'web': 0, 'fox': 0, 'fox_bytes': 0, 'web_connected': 0, 'fox_connected': 0}
    threads = []
    if viewer:
        proc, urls = start_viewer(args.fps)
        threads.append(threading.Thread(target=lambda: asyncio.run(_clients(
            None if args.browser else urls['web'], urls['foxglove'], counts, stop)), daemon=True))
        threads[-1].start()
        if args.browser:
            threads.append(start_browser(urls['web'], stop, counts))
        deadline = time.monotonic() + 60
        while not (counts['web_connected'] and counts['fox_connected']):
            if time.monotonic() > deadline:
                raise RuntimeError('viewer clients did not connect')
            time.sleep(0.1)
        cpu0 = cpu_seconds(proc.pid)
    load = loadavg()
    t0 = time.monotonic()
    report = demo.run_processes(params, frames, None, args.seconds * 3 + 60.0)
    wall = time.monotonic() - t0
    out = dict(report.as_dict(), frames_sent=frames, loadavg_before=load, viewer=viewer)
    if viewer:
        out['viewer_cpu_s'] = cpu_seconds(proc.pid) - cpu0
        stop.set()
        for t in threads:
            t.join(timeout=30)
        out['client_updates'] = {'web': counts['web'], 'foxglove_messages': counts['fox'],
                                 'foxglove_MB': round(counts['fox_bytes'] / 1e6, 2)}
        out['stream_wall_s'] = wall
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=20)
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--rate', type=float, default=1000.0, help='frames per second (default 1000)')
    p.add_argument('--seconds', type=float, default=20.0,
                   help='stream duration per run (default 20)')
    p.add_argument('--repeats', type=int, default=2, help='runs per variant (default 2)')
    p.add_argument('--fps', type=float, default=30.0, help='viewer update rate (default 30)')
    p.add_argument('--browser', action='store_true', help='headless chromium on the page '
                   'instead of a /ws client')
    add_out_argument(p, 'bench_viewers')
    args = p.parse_args(argv)
    rec = Recorder('bench_viewers', args)

    demo_args = demo.parse_args(['--quiet', '--rate', str(args.rate)])
    setup = demo.prepare(demo_args, lambda text: print(f'[bench] {text}', file=sys.stderr))
    frames = int(args.rate * args.seconds)
    params = demo.node_parameters(demo_args, setup)
    params['simulator_node']['perturbations'] = setup.test_perturbations
    params['simulator_node']['max_frames'] = frames
    results = []
    for i in range(args.repeats):
        for viewer in (False, True):
            r = one_run(args, params, frames, viewer)
            results.append(r)
            extra = (f", viewer CPU {r['viewer_cpu_s']:.1f} s "
                     f"({100 * r['viewer_cpu_s'] / r['stream_wall_s']:.0f} % of a core), "
                     f"clients got {r['client_updates']}" if viewer else '')
            print(f"run {i + 1} {'with viewer   ' if viewer else 'without viewer'}: "
                  f"{r['labelled']:6d}/{frames} labelled ({r['labelled'] / frames:.2%}) at "
                  f"{r['frames_per_s']:.1f} frames/s, latency p50 {r['latency_p50_ms']:.2f} ms "
                  f"p99 {r['latency_p99_ms']:.2f} ms, loadavg {r['loadavg_before']}{extra}",
                  flush=True)
    base = [r['labelled'] / frames for r in results if not r['viewer']]
    view = [r['labelled'] / frames for r in results if r['viewer']]
    ratio = statistics.median(view) / statistics.median(base)
    print(f'median labelled fraction: without viewer {statistics.median(base):.4f}, with viewer '
          f'{statistics.median(view):.4f}; ratio {ratio:.4f} (throughput loss {1 - ratio:.2%})')
    fb = statistics.median(r['frames_per_s'] for r in results if not r['viewer'])
    fv = statistics.median(r['frames_per_s'] for r in results if r['viewer'])
    print(f'median frames/s through the graph: without viewer {fb:.1f}, with viewer {fv:.1f}; '
          f'ratio {fv / fb:.4f}')
    print(f'loadavg now {loadavg()} (2 cores, shared with other jobs)')
    rec.save({'runs': results, 'ratio': ratio, 'frames_per_s_ratio': fv / fb})
    return 0


if __name__ == '__main__':
    sys.exit(main())
