"""Pure parts of the live viewers (no rclpy): colour map, scores, latency, decimation, stamps,
class probabilities and per-press decisions.

Everything here works on numpy arrays and plain values so it is tested without a graph.
"""

from __future__ import annotations

import json
import math
import struct
import threading
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from tactile_common.core.cdr import read_image

#: Matplotlib's viridis at 9 evenly spaced points (RGB, 0..255); :func:`colour_lut` interpolates.
VIRIDIS_ANCHORS = np.array([
    [68, 1, 84], [71, 45, 123], [59, 82, 139], [44, 114, 142], [33, 145, 140],
    [40, 174, 128], [94, 201, 98], [173, 220, 48], [253, 231, 37]], dtype=np.float64)


def colour_lut(n: int = 256) -> np.ndarray:
    """``(n, 3)`` uint8 colour table, dark (low force) to bright yellow (high force)."""
    x = np.linspace(0.0, 1.0, len(VIRIDIS_ANCHORS))
    t = np.linspace(0.0, 1.0, n)
    lut = np.stack([np.interp(t, x, VIRIDIS_ANCHORS[:, c]) for c in range(3)], axis=1)
    return np.round(lut).astype(np.uint8)


LUT = colour_lut()


def heatmap_rgb(image: np.ndarray, vmin: float, vmax: float) -> np.ndarray:
    """``(H, W)`` forces (N) -> ``(H, W, 3)`` uint8 RGB through :data:`LUT`, clipped to
    ``[vmin, vmax]`` (``vmax <= vmin`` uses the frame's own min..max). Non-finite -> lowest."""
    a = np.asarray(image, dtype=np.float64)
    if not vmax > vmin:
        finite = a[np.isfinite(a)]
        vmin, vmax = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
        if not vmax > vmin:
            vmax = vmin + 1.0
    t = np.nan_to_num((a - vmin) / (vmax - vmin), nan=0.0, posinf=1.0, neginf=0.0)
    idx = np.clip(np.floor(t * (len(LUT) - 1) + 0.5), 0, len(LUT) - 1).astype(np.intp)
    return LUT[idx]


class Decimator:
    """Lets through at most ``rate_hz`` events per second (viewers do not need 1 kHz)."""

    def __init__(self, rate_hz: float):
        self.period = 1.0 / rate_hz
        self.next_t = 0.0

    def due(self, now: float) -> bool:
        if now < self.next_t:
            return False
        # schedule from the due time, not from now, so the average rate holds; after a stall
        # of more than a period start afresh instead of bursting to catch up
        late = now - self.next_t
        self.next_t = self.next_t + self.period if late < self.period else now + self.period
        return True


class LabelScore:
    """Running accuracy and confusion matrix from predicted and true labels matched by stamp.

    A frame counts once both its predicted and true label have been seen (either order); labels
    still waiting for their partner are kept for the last ``pending`` stamps only.
    """

    def __init__(self, pending: int = 5000):
        self.pending = pending
        self._pred: dict[int, str] = {}
        self._truth: dict[int, str] = {}
        self.classes: list[str] = []
        self.counts: dict[tuple[str, str], int] = {}
        self.matched = 0
        self.correct = 0

    def _class(self, name: str) -> None:
        if name not in self.classes:
            self.classes.append(name)

    def add(self, kind: str, stamp_ns: int, name: str) -> None:
        """``kind`` is ``'pred'`` or ``'truth'``."""
        mine, other = (self._pred, self._truth) if kind == 'pred' else (self._truth, self._pred)
        self._class(name)
        partner = other.pop(stamp_ns, None)
        if partner is None:
            mine[stamp_ns] = name
            if len(mine) > self.pending:
                mine.pop(next(iter(mine)))
            return
        pred, truth = (name, partner) if kind == 'pred' else (partner, name)
        self.counts[(truth, pred)] = self.counts.get((truth, pred), 0) + 1
        self.matched += 1
        self.correct += pred == truth

    @property
    def accuracy(self) -> float | None:
        return self.correct / self.matched if self.matched else None

    def confusion(self) -> tuple[list[str], list[list[int]]]:
        """``(classes, matrix)``, classes sorted by name (a stable layout whatever arrives
        first); ``matrix[i][j]`` = frames of true class i predicted as j."""
        names = sorted(self.classes)
        return names, [[self.counts.get((t, p), 0) for p in names] for t in names]


class LatencyWindow:
    """p50 / p99 of the last ``n`` latencies (seconds in, milliseconds out)."""

    def __init__(self, n: int = 1000):
        self.values: deque[float] = deque(maxlen=n)

    def add(self, seconds: float) -> None:
        self.values.append(seconds)

    def percentiles(self) -> dict | None:
        if not self.values:
            return None
        p50, p99 = np.percentile(np.fromiter(self.values, dtype=np.float64), [50, 99])
        return {'p50_ms': round(float(p50) * 1e3, 3), 'p99_ms': round(float(p99) * 1e3, 3),
                'n': len(self.values)}


class ArrivalRate:
    """Frames per second of a stream over the last ``window_s`` seconds of arrivals (seconds).

    With acquisition stamps (``add(t, stamp)``) the rate is timed by the stamps: a viewer that was
    descheduled and then drains a burst of queued messages (arrivals milliseconds apart) still
    reports the publisher's rate. Arrival times decide what is in the window, so a silent stream
    falls to 0.
    """

    def __init__(self, window_s: float = 2.0):
        self.window_s = window_s
        self.times: deque[float] = deque()
        self.stamps: deque[float | None] = deque()
        self.total = 0

    def add(self, t: float, stamp: float | None = None) -> None:
        self.times.append(t)
        self.stamps.append(stamp)
        self.total += 1

    def rate(self, now: float) -> float:
        while self.times and now - self.times[0] > self.window_s:
            self.times.popleft()
            self.stamps.popleft()
        if len(self.times) < 2:
            return 0.0
        stamps = [s for s in self.stamps if s is not None]
        if len(stamps) == len(self.stamps):
            span = max(stamps) - min(stamps)
            if span > 0:
                return (len(stamps) - 1) / span
        return (len(self.times) - 1) / max(now - self.times[0], 1e-9)


def cdr_header(cdr: bytes) -> tuple[int, str | None]:
    """``(stamp_ns, frame_id)`` from the CDR bytes of any message that *starts* with a
    ``std_msgs/Header`` (Image, Header, PoseStamped): 4-byte encapsulation, int32 sec, uint32
    nanosec, uint32 string length (incl. NUL), chars. Reading them costs ~1 us; a full
    deserialisation of a 64 x 64 image ~11 us, so the viewer decodes images only when it draws."""
    little = cdr[1] == 1
    e = '<' if little else '>'
    sec, nanosec, n = struct.unpack_from(e + 'iII', cdr, 4)
    frame = bytes(cdr[16:16 + max(n - 1, 0)]).decode('utf-8', 'replace') if n else ''
    return sec * 1_000_000_000 + nanosec, frame


@dataclass
class NodeHealth:
    """One node's newest ``/diagnostics`` status."""
    name: str
    level: int
    message: str
    values: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        v = self.values
        return {'name': self.name, 'level': self.level, 'message': self.message,
                'received': v.get('received'), 'published': v.get('published'),
                'dropped': v.get('dropped'),
                'latency_p50_ms': v.get('latency_p50_ms'),
                'latency_p99_ms': v.get('latency_p99_ms')}


#: Stream topics whose end-to-end latency (arrival at the viewer - acquisition stamp) is shown,
#: one per pipeline stage: stamps are copied end to end, so this is the delay up to that node.
LATENCY_STAGES = {'image': 'simulator', 'measurements': 'compressor', 'recovered': 'recovery',
                  'label': 'classifier'}


def read_probabilities(cdr: bytes, top: int) -> tuple[int, list[tuple[str, float]], int]:
    """``tactile/class_probabilities`` CDR -> ``(stamp_ns, [(class, p)] of the ``top`` most
    probable, highest first, M)``. Raises ``ValueError`` (``CdrError`` is one) on anything that is
    not a 1 x M 32FC1 row of finite values whose frame_id names M classes."""
    v = read_image(cdr)
    names = v.frame_id.split(',')
    m = len(names)
    if v.encoding != '32FC1' or v.height != 1 or v.width != m or len(v.data) != 4 * m:
        raise ValueError(f'{v.height} x {v.width} {v.encoding!r}, {len(v.data)} bytes, '
                         f'{m} class names')
    p = np.frombuffer(v.data, dtype='>f4' if v.is_bigendian else '<f4')
    if not np.all(np.isfinite(p)):
        raise ValueError('non-finite probability')
    order = np.argsort(-p, kind='stable')[:top]
    return v.stamp_ns, [(names[i], round(float(p[i]), 6)) for i in order], m


@dataclass
class Decision:
    """One press's decision as shown: ``truth`` (the true label of the deciding frame, by stamp)
    stays None until that frame's truth has been seen, ``correct`` with it."""
    seq: int
    press: int
    decided: str
    confidence: float
    time_ms: float
    stamp_ns: int
    truth: str | None = None

    @property
    def correct(self) -> bool | None:
        return None if self.truth is None else self.truth == self.decided

    def as_dict(self) -> dict:
        return {'seq': self.seq, 'press': self.press, 'class': self.decided,
                'confidence': self.confidence, 'time_ms': self.time_ms,
                'stamp_ns': self.stamp_ns, 'truth': self.truth, 'correct': self.correct}


def parse_decision(text: str | bytes, seq: int) -> Decision:
    """A ``tactile/decision`` JSON -> :class:`Decision`; ``ValueError`` if it is not one."""
    try:
        d = json.loads(text)
        stamp = d['stamp']
        fields = (d['press'], d['class'], d['confidence'], d['time_since_onset_s'],
                  stamp['sec'], stamp['nanosec'])
    except (KeyError, TypeError, RecursionError) as exc:   # also a list or number, not a dict
        raise ValueError(f'{type(exc).__name__}: {exc}') from exc
    press, name, conf, t, sec, nanosec = fields
    # bool is an int in Python: a JSON true is no press id
    if not all(isinstance(x, int) and not isinstance(x, bool) for x in (press, sec, nanosec)):
        raise ValueError('press, stamp.sec and stamp.nanosec must be integers')
    if sec < 0 or not 0 <= nanosec < 1_000_000_000:
        raise ValueError(f'stamp {sec} s {nanosec} ns is no time')
    if not isinstance(name, str) or not name:
        raise ValueError('class must be a non-empty string')
    if not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
               for x in (conf, t)):
        raise ValueError('confidence and time_since_onset_s must be finite numbers')
    return Decision(seq, press, name, float(conf), round(float(t) * 1e3, 3),
                    sec * 1_000_000_000 + nanosec)


class PressDecisions:
    """The last ``n`` decisions and the running count of presses decided correctly.

    A decision is judged by the true label of its deciding frame (frames of a press all carry the
    press's class), matched by stamp in either order like :class:`LabelScore`; decisions still
    waiting for that truth are kept for the last ``pending`` stamps only.
    """

    def __init__(self, n: int = 10, pending: int = 1000):
        self.recent: deque[Decision] = deque(maxlen=n)
        self.pending = pending
        self._waiting: dict[int, list[Decision]] = {}
        self.decided = 0
        self.judged = 0
        self.correct = 0

    def _judge(self, d: Decision, truth: str) -> None:
        d.truth = truth
        self.judged += 1
        self.correct += d.correct

    def add(self, d: Decision, truth: str | None) -> None:
        """A new decision and its deciding frame's truth if already known (else None)."""
        self.decided += 1
        self.recent.append(d)
        if truth is not None:
            self._judge(d, truth)
            return
        self._waiting.setdefault(d.stamp_ns, []).append(d)
        if len(self._waiting) > self.pending:
            self._waiting.pop(next(iter(self._waiting)))

    def truth(self, stamp_ns: int, name: str) -> None:
        """A frame's true label: judges the decisions that waited for it."""
        for d in self._waiting.pop(stamp_ns, ()):
            self._judge(d, name)

    def summary(self) -> dict:
        return {'decided': self.decided, 'judged': self.judged, 'correct': self.correct,
                'accuracy': self.correct / self.judged if self.judged else None}


class ViewerState:
    """What the viewers show, fed from ROS callbacks (any thread), read by the render tick.

    Callbacks store the newest raw CDR of each image topic (decoded only when drawn) and the
    labels; :meth:`frame` returns one consistent snapshot as plain values.
    """

    def __init__(self, latency_n: int = 1000, decisions_n: int = 10, top_classes: int = 5):
        self.lock = threading.Lock()
        self.images: dict[str, tuple[int, bytes]] = {}           # kind -> (stamp_ns, cdr)
        self.score = LabelScore()
        self.latest: dict[str, tuple[int, str]] = {}  # 'pred' / 'truth' -> (stamp, class)
        self.truth_by_stamp: dict[int, str] = {}
        self.pose: tuple[int, float, float, float] | None = None  # stamp, x m, y m, yaw rad
        # Frame rate from the labels (every one is taken; images are sampled): one true label
        # per simulated frame, else one prediction per classified frame.
        self.rates = {'truth': ArrivalRate(), 'pred': ArrivalRate()}
        self.latency = {k: LatencyWindow(latency_n) for k in LATENCY_STAGES}
        self.nodes: dict[str, NodeHealth] = {}
        self.counts = {k: 0 for k in ('image', 'recovered', 'measurements', 'label', 'truth',
                                      'probabilities', 'decision')}
        # malformed messages per kind: counted and shown, never raised into the ROS thread
        self.drops = {'probabilities': 0, 'decision': 0}
        self.top_classes = top_classes
        self.probabilities: dict | None = None   # {stamp_ns, top: [[class, p]], classes: M}
        self.presses = PressDecisions(decisions_n)

    def _latency(self, kind: str, stamp_ns: int, wall_ns: int) -> None:
        if stamp_ns > 0:
            self.latency[kind].add((wall_ns - stamp_ns) / 1e9)

    def on_stream(self, kind: str, cdr: bytes, wall_ns: int) -> None:
        """A raw image-like message (``kind`` image / recovered / measurements) received at
        ``wall_ns`` (system clock, the clock of the acquisition stamps)."""
        stamp, _ = cdr_header(cdr)
        with self.lock:
            self.counts[kind] += 1
            if kind in self.latency:
                self._latency(kind, stamp, wall_ns)
            if kind != 'measurements':
                self.images[kind] = (stamp, cdr)

    def on_label(self, kind: str, cdr: bytes, wall_ns: int) -> None:
        """A raw ``std_msgs/Header`` label: ``kind`` 'pred' (tactile/label) or 'truth'."""
        stamp, name = cdr_header(cdr)
        with self.lock:
            self.counts['label' if kind == 'pred' else 'truth'] += 1
            self.rates[kind].add(wall_ns / 1e9, stamp / 1e9 if stamp else None)
            self.latest[kind] = (stamp, name)
            self.score.add(kind, stamp, name)
            if kind == 'pred':
                self._latency('label', stamp, wall_ns)
            else:
                self.truth_by_stamp[stamp] = name
                if len(self.truth_by_stamp) > 5000:
                    self.truth_by_stamp.pop(next(iter(self.truth_by_stamp)))
                self.presses.truth(stamp, name)

    def on_probabilities(self, cdr: bytes, wall_ns: int) -> None:
        """A raw ``tactile/class_probabilities`` message (decoded here: the viewer takes at most
        one per poll, and a malformed one must be counted when it comes)."""
        try:
            stamp, top, m = read_probabilities(cdr, self.top_classes)
        except (ValueError, IndexError, struct.error):
            with self.lock:
                self.drops['probabilities'] += 1
            return
        with self.lock:
            self.counts['probabilities'] += 1
            self.probabilities = {'stamp_ns': stamp, 'top': [list(t) for t in top], 'classes': m}

    def on_decision(self, text: str | bytes, wall_ns: int) -> None:
        """A ``tactile/decision`` JSON text (one per press)."""
        with self.lock:
            try:
                d = parse_decision(text, self.presses.decided)
            except ValueError:               # json.JSONDecodeError and UnicodeDecodeError too
                self.drops['decision'] += 1
                return
            self.counts['decision'] += 1
            self.presses.add(d, self.truth_by_stamp.get(d.stamp_ns))

    def on_pose(self, stamp_ns: int, x: float, y: float, yaw: float) -> None:
        with self.lock:
            self.pose = (stamp_ns, x, y, yaw)

    def on_diagnostics(self, statuses: list[NodeHealth]) -> None:
        with self.lock:
            for s in statuses:
                self.nodes[s.name] = s

    def frame(self, now_s: float | None = None) -> dict:
        """A snapshot at ``now_s`` (system clock s): image CDRs by kind, labels, accuracy,
        confusion, fps, latency, nodes."""
        now_s = time.time() if now_s is None else now_s
        with self.lock:
            pred = self.latest.get('pred')
            truth = self.latest.get('truth')
            if pred is not None and pred[0] in self.truth_by_stamp:
                truth = (pred[0], self.truth_by_stamp[pred[0]])   # the truth of the shown frame
            classes, matrix = self.score.confusion()
            return {
                'images': dict(self.images),
                'pred': pred, 'truth': truth,
                'accuracy': self.score.accuracy, 'matched': self.score.matched,
                'classes': classes, 'confusion': matrix,
                'fps': round(self.rates['truth'].rate(now_s) or self.rates['pred'].rate(now_s), 2),
                'latency': {LATENCY_STAGES[k]: w.percentiles() for k, w in self.latency.items()},
                'nodes': [n.as_dict() for _, n in sorted(self.nodes.items())],
                'pose': self.pose,
                'counts': dict(self.counts),
                'drops': dict(self.drops),
                'probabilities': self.probabilities,
                'decisions': [d.as_dict() for d in reversed(self.presses.recent)],  # newest first
                'presses': self.presses.summary(),
            }


class Renderer:
    """Decodes the newest image CDRs of a :meth:`ViewerState.frame` (cached by stamp: an image
    is decoded once however many ticks show it) and colour-maps them on a fixed 0..vmax scale."""

    def __init__(self, decode, vmax: float):
        self.decode = decode
        self.vmax = vmax
        self._cache: dict[str, tuple[int, np.ndarray | None, np.ndarray | None]] = {}

    def images(self, frame: dict) -> dict[str, tuple[int, np.ndarray, np.ndarray]]:
        """kind -> ``(stamp_ns, forces (H, W) float32, rgb (H, W, 3) uint8)`` for decodable
        images."""
        out = {}
        for kind, (stamp, cdr) in frame['images'].items():
            cached = self._cache.get(kind)
            if cached is None or cached[0] != stamp:
                forces = self.decode(cdr)
                rgb = None if forces is None else heatmap_rgb(forces, 0.0, self.vmax)
                cached = self._cache[kind] = (stamp, forces, rgb)
            if cached[1] is not None:
                out[kind] = cached
        return out


def stats(frame: dict) -> dict:
    """The JSON-able numbers of a frame (no images): labels, accuracy, confusion, fps, latency,
    per-node diagnostics, the newest class probabilities and the recent decisions per press."""
    pred, truth = frame['pred'], frame['truth']
    return {
        'pred': pred[1] if pred else None, 'pred_stamp_ns': pred[0] if pred else None,
        'truth': truth[1] if truth else None, 'truth_stamp_ns': truth[0] if truth else None,
        'accuracy': frame['accuracy'], 'matched': frame['matched'],
        'classes': frame['classes'], 'confusion': frame['confusion'],
        'fps': frame['fps'], 'latency': frame['latency'], 'nodes': frame['nodes'],
        'counts': frame['counts'], 'drops': frame['drops'],
        'probabilities': frame['probabilities'], 'decisions': frame['decisions'],
        'presses': frame['presses'],
    }
