"""Screenshot of ``tactile view --web`` on the demo's graph (docs/images/view_web.png).

Starts simulator, compressor, recovery and classifier nodes as processes with the demo's cached
model, the web viewer, headless Debian chromium (playwright), waits ``--seconds`` and saves the
page. Run with the venv's python: ``.venv/bin/python scripts/view_screenshot.py``.
"""

from __future__ import annotations

import argparse
import queue
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

from tactile_common.ros.env import apply_ros_defaults

apply_ros_defaults()

from tactile_bringup import demo  # noqa: E402

BIN = Path(sys.executable).parent
ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--out', type=Path, default=ROOT / 'docs' / 'images' / 'view_web.png')
    p.add_argument('--rate', type=float, default=100.0)
    p.add_argument('--seconds', type=float, default=8.0)
    args = p.parse_args(argv)
    dargs = demo.parse_args(['--quiet', '--rate', str(args.rate)])
    setup = demo.prepare(dargs, lambda t: print(f'[shot] {t}', file=sys.stderr))
    params = demo.node_parameters(dargs, setup)
    params['simulator_node']['max_frames'] = 0          # cycle for as long as we look
    params['recovery_node'] = {'max_iter': 50}
    procs = []
    try:
        for name in ('compressor_node', 'classifier_node', 'recovery_node', 'simulator_node'):
            procs.append(subprocess.Popen([str(BIN / name)] + demo._ros_args(params[name]),
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        view = subprocess.Popen([str(BIN / 'tactile'), 'view', '--web', '--port', '0'],
                                stdout=subprocess.PIPE, text=True)
        procs.append(view)
        lines: queue.Queue = queue.Queue()
        threading.Thread(target=lambda: [lines.put(ln) for ln in view.stdout], daemon=True).start()
        url = lines.get(timeout=120).strip().split(': ', 1)[1]
        from playwright.sync_api import sync_playwright
        with sync_playwright() as pw:
            b = pw.chromium.launch(executable_path=shutil.which('chromium'), args=[
                '--no-sandbox', '--disable-gpu', '--disable-background-networking',
                '--disable-component-update', '--disable-sync', '--no-first-run'])
            page = b.new_page(viewport={'width': 1280, 'height': 900})
            page.goto(url)
            page.wait_for_function("document.getElementById('pred').textContent !== '?'",
                                   timeout=60_000)
            time.sleep(args.seconds)
            args.out.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(args.out))
            b.close()
        print(args.out)
        return 0
    finally:
        for proc in procs:
            proc.terminate()
        for proc in procs:
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()


if __name__ == '__main__':
    sys.exit(main())
