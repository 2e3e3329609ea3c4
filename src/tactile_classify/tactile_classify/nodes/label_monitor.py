"""label_monitor: matches every predicted label to its frame's ground truth by stamp.

Subscribes ``/tactile/label`` (predictions) and ``/tactile/true_label`` (the simulator's truth),
both ``std_msgs/Header`` with frame_id = class id and the source frame's acquisition stamp.
Latency is the receive time of a prediction minus that acquisition stamp (both on the system
clock of this host). Used by the live demo and the pipeline benchmark.

End-to-end loss by stamp: a frame whose truth arrived but whose label never did is ``missing``
(lost or dropped anywhere between the simulator and here); truths and labels that never reached
the monitor itself are counted from the publishers' sequence numbers (``lost_truths``,
``lost_labels``; see :class:`tactile_common.ros.diagnostics.InputMonitor`).

With ``decisions=True`` it also matches the classifier's per-press ``tactile/decision`` to the
press's true class (``tactile/true_press`` gives each frame's press id, ``tactile/true_label``
its class): ``on_decision(PressDecision)`` per decision, and the report's press counts, accuracy
and decision times.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field

import numpy as np
from rclpy.node import Node

from tactile_common.core.cdr import read_header
from tactile_common.ros import topics
from tactile_common.ros.diagnostics import DropCounter


@dataclass
class LabelRecord:
    """What arrived for one frame stamp (nanoseconds)."""

    truth: str | None = None
    predictions: list = field(default_factory=list)   # [(class id, receive time ns), ...]


@dataclass(frozen=True)
class PressDecision:
    """One press's decision beside its truth (``truth`` None if no frame of the press was
    matched to its true class)."""

    press: int
    truth: str | None
    decided: str
    confidence: float
    time_since_onset_s: float

    @property
    def correct(self) -> bool:
        return self.truth == self.decided


@dataclass
class LabelReport:
    """Summary of a run: counts, accuracy, throughput and latency."""

    frames: int             # frames whose truth arrived
    labelled: int           # of those, frames with at least one prediction
    duplicates: int         # extra predictions for an already-labelled frame
    orphans: int            # predictions whose frame's truth never arrived
    correct: int
    frames_per_s: float     # frames / (last stamp - first stamp)
    latency_ms: np.ndarray  # (labelled,) receive - stamp of the first prediction, milliseconds
    lost_truths: int = 0    # truths published but never received here (sequence gaps)
    lost_labels: int = 0    # labels published but never received here (sequence gaps)
    presses: int = 0        # presses seen on tactile/true_press (decisions=True)
    decisions: list = field(default_factory=list)   # PressDecision per decided press

    @property
    def press_accuracy(self) -> float:
        """Correct decisions / presses seen (an undecided press counts as wrong)."""
        return (sum(d.correct for d in self.decisions) / self.presses if self.presses
                else float('nan'))

    @property
    def decision_time_median_ms(self) -> float:
        t = [d.time_since_onset_s * 1000 for d in self.decisions]
        return float(np.median(t)) if t else float('nan')

    @property
    def missing(self) -> int:
        """Frames whose truth arrived without any label: lost end to end, by stamp."""
        return self.frames - self.labelled

    @property
    def accuracy(self) -> float:
        return self.correct / self.labelled if self.labelled else float('nan')

    def latency_percentile(self, q: float) -> float:
        return float(np.percentile(self.latency_ms, q)) if self.latency_ms.size else float('nan')

    def as_dict(self) -> dict:
        return {'frames': self.frames, 'labelled': self.labelled, 'missing': self.missing,
                'lost_truths': self.lost_truths, 'lost_labels': self.lost_labels,
                'duplicates': self.duplicates, 'orphans': self.orphans, 'correct': self.correct,
                'accuracy': self.accuracy, 'frames_per_s': self.frames_per_s,
                'latency_p50_ms': self.latency_percentile(50),
                'latency_p99_ms': self.latency_percentile(99),
                **({'presses': self.presses, 'decided': len(self.decisions),
                    'press_accuracy': self.press_accuracy,
                    'decision_time_median_ms': self.decision_time_median_ms}
                   if self.presses else {})}


class LabelMonitor(Node):
    """Collects predictions and truths; ``on_match(stamp_ns, truth, predicted, latency_ms)`` is
    called once per frame, when both have arrived."""

    def __init__(self, on_match=None, *, decisions: bool = False, on_decision=None, **kwargs):
        super().__init__('label_monitor', **kwargs)
        self.records: dict[int, LabelRecord] = {}
        self.matched = 0   # frames with truth and at least one prediction (kept O(1) per message)
        self._on_match = on_match
        self.counter = DropCounter()   # holds the two subscriptions' loss monitors
        # raw: two 1 kHz Header streams per skin, read from their CDR bytes (no message objects)
        self._label_sub = topics.LABEL.subscription(self, self._on_label, raw=True)
        self._truth_sub = topics.TRUE_LABEL.subscription(self, self._on_truth, raw=True)
        self._on_decision = on_decision
        self.decisions: list[PressDecision] = []
        self._press_class: dict[int, str] = {}      # press id -> true class
        self._press_pending: dict[int, int] = {}    # frame stamp -> press id, truth not yet here
        if decisions:
            self._press_sub = topics.TRUE_PRESS.subscription(self, self._on_press)
            self._decision_sub = topics.DECISION.subscription(self, self._on_decision_msg)

    def _on_press(self, msg):
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        try:
            press = int(msg.source)
        except ValueError:
            count = self.counter.drop('bad_press_truth')
            self.get_logger().warning(f'dropped a press truth: source {msg.source[:40]!r} is not '
                                      f'a press id ({count} dropped)', throttle_duration_sec=5.0)
            return
        if press in self._press_class:
            return
        record = self.records.get(stamp)
        if record is not None and record.truth is not None:
            self._press_class[press] = record.truth
        else:
            self._press_pending[stamp] = press

    def _on_decision_msg(self, msg):
        try:
            d = json.loads(msg.data)
            press = int(d['press'])
            decision = PressDecision(press, self._press_class.get(press), str(d['class']),
                                     float(d['confidence']), float(d['time_since_onset_s']))
        except (ValueError, KeyError, TypeError, RecursionError) as exc:
            count = self.counter.drop('bad_decision')
            self.get_logger().warning(f'dropped a decision that is not one ({type(exc).__name__}: '
                                      f'{str(exc)[:80]}; {count} dropped)',
                                      throttle_duration_sec=5.0)
            return
        self.decisions.append(decision)
        if self._on_decision is not None:
            self._on_decision(decision)

    def _record(self, cdr: bytes):
        header = read_header(cdr)
        stamp = header.stamp_ns
        return stamp, header.frame_id, self.records.setdefault(stamp, LabelRecord())

    def _on_label(self, cdr: bytes):
        received = time.time_ns()
        stamp, name, record = self._record(cdr)
        record.predictions.append((name, received))
        if record.truth is not None and len(record.predictions) == 1:
            self._matched(stamp, record)

    def _on_truth(self, cdr: bytes):
        stamp, name, record = self._record(cdr)
        record.truth = name
        if self._press_pending:
            press = self._press_pending.pop(stamp, None)
            if press is not None:
                self._press_class.setdefault(press, name)
        if record.predictions:
            self._matched(stamp, record)

    def _matched(self, stamp: int, record: LabelRecord):
        self.matched += 1
        if self._on_match is not None:
            predicted, received = record.predictions[0]
            self._on_match(stamp, record.truth, predicted, (received - stamp) / 1e6)

    def report(self) -> LabelReport:
        truths = {s: r for s, r in self.records.items() if r.truth is not None}
        labelled = {s: r for s, r in truths.items() if r.predictions}
        stamps = sorted(truths)
        span_s = (stamps[-1] - stamps[0]) / 1e9 if len(stamps) > 1 else 0.0
        latency = np.array([(r.predictions[0][1] - s) / 1e6 for s, r in labelled.items()])
        return LabelReport(
            frames=len(truths), labelled=len(labelled),
            duplicates=sum(len(r.predictions) - 1 for r in labelled.values()),
            orphans=sum(len(r.predictions) for r in self.records.values() if r.truth is None),
            correct=sum(r.predictions[0][0] == r.truth for r in labelled.values()),
            frames_per_s=(len(stamps) - 1) / span_s if span_s > 0 else float('nan'),
            latency_ms=latency, lost_truths=self._truth_sub.monitor.total_lost,
            lost_labels=self._label_sub.monitor.total_lost,
            presses=len(self._press_class) + len(set(self._press_pending.values())
                                                 - set(self._press_class)),
            decisions=list(self.decisions))
