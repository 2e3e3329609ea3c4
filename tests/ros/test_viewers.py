"""``tactile view --web --foxglove`` against an in-process publisher of the tactile topics.

The Foxglove side is checked with a plain WebSocket client speaking the Foxglove ws-protocol
(subscribe, decode the binary message frames); the web page in a real headless browser (Debian's
chromium driven by playwright). Both check that what is shown equals what was published: the
32FC1 forces bit for bit, the heat map colour at known taxels, the label text.
"""

from __future__ import annotations

import asyncio
import json
import math
import os
import queue
import shutil
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import Image
from std_msgs.msg import Header, String

from tactile_common.ros.conversions import array_to_image, label_header, ns_to_stamp, pose_stamped
from tactile_common.ros.qos import PUBLISHER_QOS
from tactile_tools.viewers.core import heatmap_rgb

pytestmark = pytest.mark.processes

BIN = Path(sys.executable).parent
NS = '/tv'
VMAX = 0.02
TAXELS = [(0, 0), (10, 20), (12, 22), (31, 40), (63, 63), (40, 5)]
#: Columns of the published class probabilities: the label's column gets 0.7, the others 0.1.
PROBA_CLASSES = ['cup', 'drill', 'tuna_can', 'banana']


def pattern(kind: int) -> np.ndarray:
    """Two distinct 64 x 64 frames with forces across the whole colour scale."""
    r, c = np.mgrid[0:64, 0:64]
    a = (r * 64 + c) / 4095.0 * VMAX if kind == 0 else ((63 - r) + (c % 7) * 5) / 100.0 * VMAX
    return a.astype(np.float32)


class Publisher:
    """Publishes frame ``self.kind`` and label ``self.label`` at 50 Hz (namespace /tv), its class
    probabilities, and every 25th frame a decision: even presses decide the label (right), odd
    ones 'banana' (wrong), 12.5 ms after onset."""

    def __init__(self):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=int(os.environ['ROS_DOMAIN_ID']))
        self.node = rclpy.create_node('tv_pub', namespace=NS, context=self.ctx)
        n = self.node
        self.pubs = {k: n.create_publisher(t, name, PUBLISHER_QOS) for k, t, name in (
            ('image', Image, 'tactile/image'), ('recovered', Image, 'tactile/recovered'),
            ('label', Header, 'tactile/label'), ('truth', Header, 'tactile/true_label'),
            ('diag', DiagnosticArray, '/diagnostics'), ('pose', PoseStamped, 'tactile/true_pose'),
            ('proba', Image, 'tactile/class_probabilities'),
            ('decision', String, 'tactile/decision'))}
        self.kind, self.label, self.count, self.presses = 0, 'cup', 0, 0
        self.stamps: dict[int, tuple[int, str]] = {}
        n.create_timer(0.02, self._tick)
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(n)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _tick(self):
        self.count += 1
        stamp_ns = time.time_ns()
        stamp = ns_to_stamp(stamp_ns)
        kind, label = self.kind, self.label
        self.stamps[stamp_ns] = (kind, label)
        frame = pattern(kind)
        self.pubs['image'].publish(array_to_image(frame, stamp, 'tactile_skin'))
        self.pubs['recovered'].publish(array_to_image(frame[::-1].copy(), stamp, 'tactile_skin'))
        self.pubs['truth'].publish(label_header(stamp, label))
        self.pubs['pose'].publish(pose_stamped(stamp, 'tactile_skin', 0.002 * (kind + 1), -0.001,
                                               math.radians(30)))
        self.pubs['label'].publish(label_header(stamp, label if self.count % 4 else 'banana'))
        proba = np.array([[0.7 if c == label else 0.1 for c in PROBA_CLASSES]], np.float32)
        self.pubs['proba'].publish(array_to_image(proba, stamp, ','.join(PROBA_CLASSES)))
        if self.count % 25 == 0:
            decided = label if self.presses % 2 == 0 else 'banana'
            self.pubs['decision'].publish(String(data=json.dumps({
                'press': self.presses, 'class': decided, 'confidence': 0.9,
                'time_since_onset_s': 0.0125, 'frames': 13, 'rule': 'consecutive',
                'threshold': 0.9, 'stamp': {'sec': stamp.sec, 'nanosec': stamp.nanosec},
                'onset': {'sec': stamp.sec, 'nanosec': stamp.nanosec}})))
            self.presses += 1
        if self.count % 25 == 0:
            self.pubs['diag'].publish(DiagnosticArray(status=[DiagnosticStatus(
                name='/tv/compressor_node: messages', message='ok', values=[
                    KeyValue(key='received', value=str(self.count)),
                    KeyValue(key='published', value=str(self.count)),
                    KeyValue(key='dropped', value='3')])]))

    def _spin(self):
        while not self.stop.is_set():
            self.executor.spin_once(timeout_sec=0.01)

    def close(self):
        self.stop.set()
        self.thread.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()
        self.ctx.try_shutdown()


@pytest.fixture(scope='module')
def viewer():
    pub = Publisher()
    proc = subprocess.Popen([str(BIN / 'tactile'), 'view', '--web', '--foxglove', '--port', '0',
                             '--foxglove-port', '0', '--fps', '30', '--ros-args', '-r',
                             f'__ns:={NS}'], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [lines.put(ln) for ln in proc.stdout], daemon=True).start()
    urls = {}
    deadline = time.monotonic() + 30
    try:
        while len(urls) < 2:
            assert time.monotonic() < deadline and proc.poll() is None, proc.stderr.read()
            try:
                key, url = lines.get(timeout=0.5).strip().split(': ', 1)
                urls[key] = url
            except queue.Empty:
                pass
        yield pub, urls
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
        pub.close()
    assert proc.returncode == 0, proc.stderr.read()


def test_viewers_bind_localhost_by_default(viewer):
    _, urls = viewer
    assert urls['web'].startswith('http://127.0.0.1:')
    assert urls['foxglove'].startswith('ws://127.0.0.1:')


# -- Foxglove ------------------------------------------------------------------------------------

def protobuf_fields(buf: bytes) -> dict[int, list]:
    """Minimal protobuf wire decoder: field number -> values (int, or bytes for
    length-delimited)."""
    out, i = {}, 0
    while i < len(buf):
        key, i = _varint(buf, i)
        num, wire = key >> 3, key & 7
        if wire == 0:
            val, i = _varint(buf, i)
        elif wire == 1:
            val, i = struct.unpack_from('<Q', buf, i)[0], i + 8
        elif wire == 2:
            n, i = _varint(buf, i)
            val, i = bytes(buf[i:i + n]), i + n
        elif wire == 5:
            val, i = struct.unpack_from('<I', buf, i)[0], i + 4
        else:
            raise ValueError(f'wire type {wire}')
        out.setdefault(num, []).append(val)
    return out


def _varint(buf, i):
    shift = value = 0
    while True:
        b = buf[i]
        i += 1
        value |= (b & 0x7F) << shift
        shift += 7
        if not b & 0x80:
            return value, i


def raw_image_fields():
    """Field numbers of foxglove.RawImage, found by encoding a known message with the SDK."""
    from foxglove.messages import RawImage
    f = protobuf_fields(RawImage(width=11, height=22, encoding='enc', step=33, data=b'dd',
                                 frame_id='fid').encode())
    names = {11: 'width', 22: 'height', 33: 'step', b'enc': 'encoding', b'dd': 'data',
             b'fid': 'frame_id'}
    return {names[v[0]]: k for k, v in f.items() if v[0] in names}


def foxglove_receive(url, want, timeout_s=20.0):
    """Subscribe to every channel; return {topic: [decoded payloads]} once ``want(got)`` holds."""
    import websockets

    async def run():
        got: dict[str, list] = {}
        async with websockets.connect(url,
                                      subprotocols=['foxglove.sdk.v1', 'foxglove.websocket.v1'],
                                      proxy=None, max_size=None) as ws:
            channels, subs = {}, {}
            deadline = time.monotonic() + timeout_s
            while time.monotonic() < deadline:
                msg = await asyncio.wait_for(ws.recv(), timeout=deadline - time.monotonic())
                if isinstance(msg, str):
                    d = json.loads(msg)
                    if d['op'] == 'advertise':
                        new = [c for c in d['channels'] if c['id'] not in channels]
                        for c in new:
                            channels[c['id']] = c
                            subs[len(subs) + 1] = c
                        await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                            {'id': sid, 'channelId': c['id']} for sid, c in subs.items()
                            if c in new]}))
                    continue
                assert msg[0] == 0x01, f'unexpected binary opcode {msg[0]}'
                sid, log_time = struct.unpack_from('<IQ', msg, 1)
                c = subs[sid]
                body = msg[13:]
                value = json.loads(body) if c['encoding'] == 'json' else protobuf_fields(body)
                got.setdefault(c['topic'], []).append((c, log_time, value))
                if want(got):
                    return got
        raise AssertionError(f'foxglove: condition not met in {timeout_s} s; got topics '
                             f'{list(got)}')
    return asyncio.run(run())


def _image(fields, value):
    f = {name: value[num][0] for name, num in fields.items() if num in value}
    return f, np.frombuffer(f['data'], dtype='<f4' if f['encoding'] == b'32FC1' else np.uint8)


def test_foxglove_frames_and_labels_equal_what_was_published(viewer):
    pub, urls = viewer
    fields = raw_image_fields()
    for kind, label in ((0, 'cup'), (1, 'drill')):
        pub.kind, pub.label = kind, label
        switched = time.time_ns()

        def fresh(got, topic, switched=switched):
            return [v for c, t, v in got.get(topic, []) if t > switched + 100_000_000]

        def want(got):
            return all(fresh(got, f'{NS}/{t}') for t in (
                'tactile/image', 'tactile/image/heatmap', 'tactile/recovered', 'tactile/true_label',
                'tactile/label', 'tactile/true_pose', 'tactile/decision')) and got.get(
                '/diagnostics') and any(
                v['matched'] >= 50 for v in fresh(got, '/tactile/viewer_stats'))
        got = foxglove_receive(urls['foxglove'], want)
        chans = {c['topic']: c for topic, items in got.items() for c, _, _ in items[:1]}
        assert chans[f'{NS}/tactile/image']['schemaName'] == 'foxglove.RawImage'
        f, data = _image(fields, fresh(got, f'{NS}/tactile/image')[-1])
        assert (f['encoding'], f['width'], f['height'], f['step']) == (b'32FC1', 64, 64, 256)
        assert np.array_equal(data.reshape(64, 64), pattern(kind))          # bit for bit
        f, data = _image(fields, fresh(got, f'{NS}/tactile/image/heatmap')[-1])
        assert f['encoding'] == b'rgb8'
        assert np.array_equal(data.reshape(64, 64, 3), heatmap_rgb(pattern(kind), 0.0, VMAX))
        _, data = _image(fields, fresh(got, f'{NS}/tactile/recovered')[-1])
        assert np.array_equal(data.reshape(64, 64), pattern(kind)[::-1])
        truth = fresh(got, f'{NS}/tactile/true_label')[-1]
        assert truth['class'] == label and pub.stamps[truth['stamp_ns']] == (kind, label)
        assert fresh(got, f'{NS}/tactile/label')[-1]['class'] in (label, 'banana')
        pose = fresh(got, f'{NS}/tactile/true_pose')[-1]        # foxglove.PoseInFrame
        assert pose[2] == [b'tactile_skin']
        body = protobuf_fields(pose[3][0])                      # Pose {position, orientation}
        xyz = [struct.unpack('<d', struct.pack('<Q', v[0]))[0]
               for v in protobuf_fields(body[1][0]).values()]    # Vector3, zeros omitted
        assert xyz == pytest.approx([0.002 * (kind + 1), -0.001])
        q = {k: struct.unpack('<d', struct.pack('<Q', v[0]))[0]
             for k, v in protobuf_fields(body[2][0]).items()}    # Quaternion x=1 y=2 z=3 w=4
        assert (q[3],
                q[4]) == pytest.approx((math.sin(math.radians(15)), math.cos(math.radians(15))))
        decision = fresh(got, f'{NS}/tactile/decision')[-1]    # forwarded as the viewer judged it
        right = decision['press'] % 2 == 0
        assert decision['class'] == (label if right else 'banana'), decision
        assert decision['correct'] in (right, None) and decision['time_ms'] == 12.5
        assert pub.stamps[decision['stamp_ns']] == (kind, label)
        stats = fresh(got, '/tactile/viewer_stats')[-1]
        assert 35 < stats['fps'] < 65, stats
        nodes = got['/diagnostics'][-1][2]['nodes']
        assert (nodes and nodes[0]['name'] == '/tv/compressor_node: messages'
                and nodes[0]['dropped'] == 3)


@pytest.mark.pure
def test_foxglove_layout_names_existing_channels():
    from importlib.resources import files
    layout = json.loads((files('tactile_tools.viewers') / 'layouts' / 'tactile.json').read_text())
    cfg = layout['configById']
    assert {k.split('!')[0] for k in cfg} >= {'Image', 'Plot', 'RawMessages'}
    topics = {'/tactile/image/heatmap', '/tactile/recovered/heatmap', '/tactile/label',
              '/tactile/true_label', '/diagnostics', '/tactile/viewer_stats'}
    text = json.dumps(cfg)
    for t in topics:
        assert t in text, t


# -- web page in a real browser -------------------------------------------------------------------

CHROMIUM = shutil.which('chromium')


@pytest.mark.browser
@pytest.mark.skipif(CHROMIUM is None, reason='chromium not installed (scripts/install_browser.sh)')
def test_web_page_heat_map_and_label_follow_the_graph(viewer, tmp_path):
    from playwright.sync_api import sync_playwright
    pub, urls = viewer
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=[
            '--no-sandbox', '--disable-gpu', '--disable-background-networking',
            '--disable-component-update', '--disable-sync', '--no-first-run'])
        try:
            page = browser.new_page(viewport={'width': 1200, 'height': 900})
            page.goto(urls['web'])
            for kind, label in ((0, 'cup'), (1, 'drill'), (0, 'tuna_can')):
                pub.kind, pub.label = kind, label
                page.wait_for_function("document.getElementById('truth').textContent === "
                                       f"'{label}'",
                                       timeout=20_000)
                page.wait_for_timeout(300)   # let a frame of the new kind be drawn everywhere
                pixels = page.evaluate('''(taxels) => {
                    const c = document.getElementById('raw'); const s = c.width / 64;
                    const ctx = c.getContext('2d');
                    return taxels.map(([r, k]) => Array.from(
                        ctx.getImageData(Math.floor((k + 0.5) * s), Math.floor((r + 0.5) * s),
                                         1, 1).data));
                }''', TAXELS)
                want = heatmap_rgb(pattern(kind), 0.0, VMAX)
                for (r, c), px in zip(TAXELS, pixels):
                    assert px[:3] == want[r, c].tolist() and px[3] == 255, (kind, r, c, px)
                pred = page.text_content('#pred')
                assert pred in (label, 'banana'), pred
            # updates at >= 20 per second (the server sends 30)
            u0 = page.evaluate('window.__updates')
            page.wait_for_timeout(2000)
            rate = (page.evaluate('window.__updates') - u0) / 2.0
            assert rate >= 20, f'page updated {rate} times a second'
            assert float(page.text_content('#fps')) > 35
            assert '/tv/compressor_node: messages' in page.text_content('#nodes')
            assert page.text_content('#accuracy').endswith('%')
            # probability bars of the newest frame and the recent decisions per press
            page.wait_for_function('''() => {
                const cells = (sel) => Array.from(document.querySelectorAll(sel),
                                                  (td) => td.textContent);
                const proba = cells('#proba tr:first-child td');
                const verdicts = cells('#decisions td:last-child');
                return proba[0] === 'tuna_can' && verdicts.includes('right') &&
                       verdicts.includes('wrong, tuna_can');
            }''', timeout=20_000)
            def table(sel):     # [[cell text]] per row with cells (the header has th only)
                return [r for r in page.evaluate(f"""Array.from(document.querySelectorAll(
                    '{sel} tr'), (tr) => Array.from(tr.cells, (td) => td.textContent))""")
                    if r and not r[0] == 'press']
            proba = table('#proba')
            assert proba == [['tuna_can', '', '70.0 %']] + [[c, '', '10.0 %'] for c in (
                'cup', 'drill', 'banana')], proba       # highest first, then the class order
            widths = page.evaluate("""Array.from(document.querySelectorAll('#proba .bar'),
                                          (b) => b.getBoundingClientRect().width)""")
            assert widths[0] > 50 and widths[0] / widths[1] == pytest.approx(7, rel=0.05), widths
            rows = table('#decisions')
            assert rows and all(r[2:4] == ['0.900', '12.5 ms'] for r in rows), rows
            for press, name, _, _, verdict in rows:     # even presses right, odd 'banana'
                if int(press) % 2 == 0:
                    assert name != 'banana' and verdict in ('right', 'truth unknown'), rows
                else:
                    assert name == 'banana' and (verdict.startswith('wrong, ')
                                                 or verdict == 'truth unknown'), rows
            correct, judged = map(int, page.text_content('#presses').split()[0:3:2])
            assert 0 < correct < judged, page.text_content('#presses')
            page.screenshot(path=str(tmp_path / 'view.png'))
        finally:
            browser.close()
