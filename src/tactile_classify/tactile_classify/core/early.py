"""Deciding while the press is still happening: contact detection and one decision per press.

A press is a run of frames, each with class probabilities (``calibration.py``) and a time. A
decision rule reads them in order and emits **at most one** decision per press, as early as its
threshold allows; the threshold trades decision time for accuracy.

:class:`ConsecutiveRule`
    Decide class c at the first frame where c has been the most probable class with probability
    >= ``threshold`` for ``k`` consecutive frames.
:class:`SequentialRule`
    Accumulate evidence over the frames of the press, ``L_f(c) = w * sum_{g <= f} log p_g(c)``,
    and decide when the posterior ``softmax(L_f)`` of some class reaches ``threshold`` (a
    multi-hypothesis sequential probability ratio test, Baum & Veeravalli 1994, on calibrated
    per-frame posteriors with a uniform prior). Frames of one press share the pose, so their
    errors are correlated: ``w <= 1`` tempers the naive product (:func:`fit_evidence_weight`
    fits it on held-out presses).

Both read one press at once (``decide``: offline, vectorised over presses with ``decide_batch``)
or frame by frame (``stream()``: the state a node keeps; ``update`` returns the decision once,
then ``None`` until ``reset`` at the next press).

:class:`ContactDetector` finds the presses in a stream: fitted on frames without contact (the
skin at rest), it accumulates evidence of contact over frames (CUSUM) and alarms at a chosen
false-alarm rate. :func:`anytime_log_evidence` is the evidence when a frame's measurements
arrive one at a time and prefix models score its first k measurements.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from tactile_classify.core.calibration import negative_log_likelihood
from tactile_classify.core.dagsvm import _EstimatorProtocol

__all__ = ['Decision', 'ConsecutiveRule', 'SequentialRule', 'ContactDetector',
           'accumulate_log_proba', 'anytime_log_evidence', 'fit_evidence_weight']

_LOG_FLOOR = 1e-12


@dataclass(frozen=True)
class Decision:
    """One decision: class index ``label`` (into the classifier's ``classes_``) at frame
    ``frame`` (index within the press) and its ``time`` (the time the caller gave that frame,
    e.g. seconds since contact onset), with the rule's ``confidence`` there."""

    label: int
    frame: int
    time: float
    confidence: float


def _check_threshold(t) -> float:
    if isinstance(t, bool) or not isinstance(t, numbers.Real) or not 0.0 < float(t) <= 1.0:
        raise ValueError(f'threshold must be a probability in (0, 1], got {t!r}')
    return float(t)


def _check_count(name, k, minimum=1) -> int:
    if isinstance(k, bool) or not isinstance(k, numbers.Integral) or k < minimum:
        raise ValueError(f'{name} must be an integer >= {minimum}, got {k!r}')
    return int(k)


def _check_press(proba, times) -> tuple[np.ndarray, np.ndarray]:
    proba = np.asarray(proba, dtype=np.float64)
    times = np.asarray(times, dtype=np.float64)
    if proba.ndim != 2 or times.shape != (proba.shape[0],):
        raise ValueError(f'proba must be (F, M) and times (F,), got {proba.shape}, {times.shape}')
    if not np.isfinite(proba).all() or np.any(proba < 0):
        raise ValueError('proba must be finite and >= 0')
    return proba, times


def _check_batch(proba, times, valid) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    proba = np.asarray(proba, dtype=np.float64)
    if proba.ndim != 3:
        raise ValueError(f'proba must be (S, F, M), got {proba.shape}')
    S, F, _ = proba.shape
    times = np.broadcast_to(np.asarray(times, dtype=np.float64), (S, F))
    valid = np.ones((S, F), dtype=bool) if valid is None else \
        np.broadcast_to(np.asarray(valid, dtype=bool), (S, F))
    if not np.isfinite(proba[valid]).all():
        raise ValueError('proba must be finite on the valid frames')
    return proba, times, valid


def _first_true(mask: np.ndarray) -> np.ndarray:
    """(S, F) bool -> (S,) index of the first True, -1 where none."""
    idx = np.argmax(mask, axis=1)
    return np.where(mask[np.arange(mask.shape[0]), idx], idx, -1)


def _batch_result(S, first, top, conf, times) -> dict:
    rows = np.arange(S)
    hit = first >= 0
    f = np.where(hit, first, 0)
    return {'decided': hit, 'label': np.where(hit, top[rows, f], -1),
            'frame': first, 'time': np.where(hit, times[rows, f], np.nan),
            'confidence': np.where(hit, conf[rows, f], np.nan)}


class _Rule(_EstimatorProtocol):
    def decide(self, proba, times) -> Decision | None:
        """One press: proba (F, M) per-frame class probabilities in frame order, times (F,).
        Returns the decision, or None if the rule never fires."""
        proba, times = _check_press(proba, times)
        r = self.decide_batch(proba[None], times[None])
        if not r['decided'][0]:
            return None
        return Decision(int(r['label'][0]), int(r['frame'][0]), float(r['time'][0]),
                        float(r['confidence'][0]))

    def stream(self) -> '_Stream':
        """Frame-by-frame state for one press at a time (``update`` / ``reset``)."""
        return _Stream(self)


class _Stream:
    """Streaming evaluation: the same decision as ``decide`` on the frames seen so far."""

    def __init__(self, rule: _Rule):
        self.rule = rule
        self.reset()

    def reset(self) -> None:
        """Forget the press (call at each new press)."""
        self.frames = 0
        self.decided: Decision | None = None
        self._run_label, self._run_len = -1, 0
        self._log_evidence = None

    def update(self, proba_row, time: float) -> Decision | None:
        """Feed one frame's (M,) probabilities; returns a Decision on the frame the rule fires,
        None otherwise (also on every frame after the decision, until ``reset``)."""
        p = np.asarray(proba_row, dtype=np.float64).reshape(-1)
        if not np.isfinite(p).all() or np.any(p < 0):
            raise ValueError('proba_row must be finite and >= 0')
        f = self.frames
        self.frames += 1
        if self.decided is not None:
            return None
        rule = self.rule
        if isinstance(rule, ConsecutiveRule):
            top = int(np.argmax(p))
            ok = p[top] >= rule.threshold
            self._run_len = self._run_len + 1 if ok and top == self._run_label else int(ok)
            self._run_label = top if ok else -1
            if self._run_len >= rule.k:
                self.decided = Decision(top, f, float(time), float(p[top]))
        else:
            lp = rule.weight * np.log(np.maximum(p, _LOG_FLOOR))
            self._log_evidence = lp if self._log_evidence is None else self._log_evidence + lp
            post = _softmax1(self._log_evidence)
            top = int(np.argmax(post))
            if self.frames >= rule.min_frames and post[top] >= rule.threshold:
                self.decided = Decision(top, f, float(time), float(post[top]))
        return self.decided


def _softmax1(z: np.ndarray) -> np.ndarray:
    e = np.exp(z - z.max())
    return e / e.sum()


class ConsecutiveRule(_Rule):
    """Confidence over a threshold for k consecutive frames, on the same class.

    Parameters (keyword only): threshold in (0, 1]; k >= 1 frames.
    """

    _param_names = ('threshold', 'k')

    def __init__(self, *, threshold=0.9, k=3):
        self.threshold = threshold
        self.k = k

    def decide_batch(self, proba, times, valid=None) -> dict:
        """Many presses at once.

        Args:
            proba: (S, F, M) per-frame probabilities. times: (S, F) or (F,) frame times.
            valid: optional (S, F) bool, frames that belong to the press (others are skipped:
                they break a run).
        Returns:
            dict of (S,) arrays: 'decided' bool, 'label' int64 (-1 undecided), 'frame' int64
            (-1), 'time' float64 (NaN), 'confidence' float64 (NaN).
        """
        thr, k = _check_threshold(self.threshold), _check_count('k', self.k)
        proba, times, valid = _check_batch(proba, times, valid)
        S, F, _ = proba.shape
        top = np.argmax(proba, axis=2)
        conf = np.take_along_axis(proba, top[..., None], axis=2)[..., 0]
        ok = valid & (conf >= thr)
        run = np.zeros((S, F), dtype=np.int64)
        for f in range(F):
            same = ok[:, f] & (top[:, f] == top[:, f - 1]) if f else np.zeros(S, dtype=bool)
            run[:, f] = np.where(ok[:, f], np.where(same, run[:, f - 1] + 1 if f else 1, 1), 0)
        return _batch_result(S, _first_true(run >= k), top, conf, times)


class SequentialRule(_Rule):
    """Accumulated log-probabilities over the press; decide when the posterior reaches a threshold.

    Parameters (keyword only):
        threshold: posterior probability in (0, 1].
        weight: evidence weight w > 0 per frame (1: frames taken as independent).
        min_frames: decide no earlier than this many frames into the press.
    """

    _param_names = ('threshold', 'weight', 'min_frames')

    def __init__(self, *, threshold=0.99, weight=1.0, min_frames=1):
        self.threshold = threshold
        self.weight = weight
        self.min_frames = min_frames

    def posterior(self, proba, valid=None) -> np.ndarray:
        """(S, F, M) -> (S, F, M) accumulated posterior after each frame (invalid frames add
        no evidence)."""
        w = self.weight
        if isinstance(w, bool) or not isinstance(w, numbers.Real) or not math.isfinite(w) or w <= 0:
            raise ValueError(f'weight must be a positive number, got {w!r}')
        proba = np.asarray(proba, dtype=np.float64)
        L = accumulate_log_proba(proba, valid) * float(w)
        L -= L.max(axis=2, keepdims=True)
        E = np.exp(L)
        return E / E.sum(axis=2, keepdims=True)

    def decide_batch(self, proba, times, valid=None) -> dict:
        """As :meth:`ConsecutiveRule.decide_batch`; 'confidence' is the accumulated posterior.
        The press's frame count (for ``min_frames``) counts valid frames only."""
        proba, times, valid = _check_batch(proba, times, valid)
        return self.decide_evidence(accumulate_log_proba(proba, valid), times, valid)

    def decide_evidence(self, log_evidence, times, valid=None) -> dict:
        """The same decision from accumulated log-probabilities (unweighted), e.g. the
        measurement-by-measurement evidence of :func:`anytime_log_evidence`.

        Args:
            log_evidence: (S, T, M) evidence after each step. times: (S, T) or (T,).
            valid: (S, T) bool steps that may decide (``min_frames`` counts them).
        Returns:
            as :meth:`ConsecutiveRule.decide_batch`.
        """
        thr = _check_threshold(self.threshold)
        n_min = _check_count('min_frames', self.min_frames)
        w = self.weight
        if isinstance(w, bool) or not isinstance(w, numbers.Real) or not math.isfinite(w) or w <= 0:
            raise ValueError(f'weight must be a positive number, got {w!r}')
        L, times, valid = _check_batch(log_evidence, times, valid)
        S = L.shape[0]
        Z = L * float(w)
        Z = Z - Z.max(axis=2, keepdims=True)
        E = np.exp(Z)
        post = E / E.sum(axis=2, keepdims=True)
        top = np.argmax(post, axis=2)
        conf = np.take_along_axis(post, top[..., None], axis=2)[..., 0]
        seen = np.cumsum(valid, axis=1)
        fire = valid & (seen >= n_min) & (conf >= thr)
        return _batch_result(S, _first_true(fire), top, conf, times)


def anytime_log_evidence(level_log_proba, valid=None) -> np.ndarray:
    """Evidence when a frame's measurements arrive one at a time.

    A frame's first ``k_1 < k_2 < ... < k_L = m`` measurements each give a prefix model's
    log-probabilities; after prefix ``l`` of frame ``f`` the evidence is that of the complete
    frames before ``f`` plus frame ``f``'s prefix-``l`` log-probabilities (it replaces, not adds
    to, the shorter prefix of the same frame).

    Args:
        level_log_proba: (L, S, F, M) ``log p`` of each prefix level (last = the full frame).
        valid: optional (S, F) bool frames of the press (others add nothing).
    Returns:
        (S, F * L, M) float64 evidence at steps (f, l) in time order (f major).
    """
    lp = np.asarray(level_log_proba, dtype=np.float64)
    if lp.ndim != 4:
        raise ValueError(f'level_log_proba must be (L, S, F, M), got {lp.shape}')
    n_lev, S, F, M = lp.shape
    if valid is not None:
        lp = np.where(np.asarray(valid, dtype=bool)[None, ..., None], lp, 0.0)
    before = np.cumsum(lp[-1], axis=1) - lp[-1]          # complete frames before f
    out = before[:, :, None, :] + np.moveaxis(lp, 0, 2)  # (S, F, L, M)
    return out.reshape(S, F * n_lev, M)


def accumulate_log_proba(proba, valid=None) -> np.ndarray:
    """(S, F, M) probabilities -> (S, F, M) running sums of ``log max(p, 1e-12)`` over the
    valid frames of each press."""
    proba = np.asarray(proba, dtype=np.float64)
    lp = np.log(np.maximum(proba, _LOG_FLOOR))
    if valid is not None:
        lp = np.where(np.broadcast_to(np.asarray(valid, dtype=bool), proba.shape[:2])[..., None],
                      lp, 0.0)
    return np.cumsum(lp, axis=1)


def fit_evidence_weight(proba, y_idx, valid=None, *, log10_range=(-2.0, 0.0)) -> float:
    """The evidence weight w that makes the accumulated posterior best calibrated on held-out
    presses: the minimiser of the mean negative log-likelihood of the true class over every
    valid frame (golden-section search on log10 w in ``log10_range``).

    Args:
        proba: (S, F, M) per-frame probabilities of held-out presses; y_idx (S,) their classes.
        valid: optional (S, F) bool.
    Returns:
        w (float).
    """
    from tactile_classify.core.calibration import _golden_min

    proba = np.asarray(proba, dtype=np.float64)
    y_idx = np.asarray(y_idx, dtype=np.int64)
    S, F, M = proba.shape
    valid = np.ones((S, F), dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
    L = accumulate_log_proba(proba, valid)
    rows = valid.reshape(-1)
    Lf = L.reshape(S * F, M)[rows]
    yf = np.repeat(y_idx, F)[rows]

    def nll(log_w):
        Z = Lf * 10.0 ** log_w
        Z = Z - Z.max(axis=1, keepdims=True)
        E = np.exp(Z)
        return negative_log_likelihood(E / E.sum(axis=1, keepdims=True), yf)

    lo, hi = (float(v) for v in log10_range)
    return float(10.0 ** _golden_min(nll, lo, hi))


class ContactDetector(_EstimatorProtocol):
    """Contact onset from the features of frames at rest, by a CUSUM test (Page 1954).

    Per frame the statistic is ``z = (mean_d ((x_d - mean_d) / scale_d)^2 - mu) / sd``, the
    mean squared z-score of the D features against the rest frames, itself standardised on them
    (``z`` ~ 0 +- 1 at rest, larger in contact). The CUSUM ``g_f = max(0, g_{f-1} + z_f -
    drift)`` alarms at ``g_f >= threshold_``: evidence accumulates over frames, so a contact too
    weak to see in one frame is still found. The press then lasts until ``n_off`` consecutive
    frames have ``z < off_level``.

    Parameters (keyword only):
        drift: CUSUM drift (in rest standard deviations per frame).
        arl: wanted average run length between false alarms at rest, frames; the threshold is
            the smallest on a grid of 0.5 steps that alarms at most ``n / arl`` times on the ``n``
            rest frames given to ``fit`` (restarted after each alarm).
        n_off, off_level: the end of a press.

    Fitted attributes: mean_, scale_ (D,); stat_mean_, stat_scale_ (float); threshold_ (float).
    """

    _param_names = ('drift', 'arl', 'n_off', 'off_level')

    def __init__(self, *, drift=0.5, arl=10_000, n_off=10, off_level=1.0):
        self.drift = drift
        self.arl = arl
        self.n_off = n_off
        self.off_level = off_level

    def fit(self, X_rest, y=None):
        """X_rest (n, D) features of frames without contact, in time order (n >= 2)."""
        X = np.asarray(X_rest, dtype=np.float64)
        if X.ndim != 2 or X.shape[0] < 2 or not np.isfinite(X).all():
            raise ValueError(f'X_rest must be a finite (n >= 2, D) array, got {X.shape}')
        arl = self.arl
        if isinstance(arl, bool) or not isinstance(arl, numbers.Real) or not arl > 1:
            raise ValueError(f'arl must be a number of frames > 1, got {arl!r}')
        self.mean_ = X.mean(axis=0)
        sd = X.std(axis=0)
        self.scale_ = np.where(sd > 0, sd, 1.0)
        self.stat_mean_, self.stat_scale_ = 0.0, 1.0
        raw = self.statistic(X)
        self.stat_mean_ = float(raw.mean())
        self.stat_scale_ = float(raw.std()) if raw.std() > 0 else 1.0
        z = self.statistic(X)
        allowed = X.shape[0] / float(arl)
        h = 0.5
        while _cusum_alarms(z, float(self.drift), h) > allowed:
            h += 0.5
        self.threshold_ = h
        return self

    def statistic(self, X) -> np.ndarray:
        """(..., D) features -> (...) standardised contact statistic ``z``."""
        Z = (np.asarray(X, dtype=np.float64) - self.mean_) / self.scale_
        return (np.mean(Z * Z, axis=-1) - self.stat_mean_) / self.stat_scale_

    def in_contact(self, X) -> np.ndarray:
        """(S, F, D) frames of S streams -> (S, F) bool: the frame belongs to a detected press
        (from its alarm frame until ``n_off`` quiet frames; the CUSUM restarts after a press)."""
        n_off = _check_count('n_off', self.n_off)
        z = self.statistic(X)
        S, F = z.shape
        out = np.zeros((S, F), dtype=bool)
        drift, h, off = float(self.drift), float(self.threshold_), float(self.off_level)
        for s in range(S):
            g, active, quiet = 0.0, False, 0
            for f in range(F):
                v = z[s, f]
                if not active:
                    g = max(0.0, g + v - drift)
                    if g >= h:
                        active, quiet, g = True, 0, 0.0
                if active:
                    quiet = quiet + 1 if v < off else 0
                    if quiet >= n_off:
                        active = False
                        out[s, f - n_off + 1:f + 1] = False
                        continue
                    out[s, f] = True
        return out

    def onset_frame(self, X) -> np.ndarray:
        """(S, F, D) -> (S,) int64 alarm frame of the first detected press, -1 if none."""
        return _first_true(self.in_contact(X))

    def stream(self) -> '_DetectorStream':
        """Frame-by-frame state (what a node keeps): ``update(x)`` -> in a press or not, the
        same as :meth:`in_contact` on the frames seen so far."""
        if not hasattr(self, 'threshold_'):
            raise ValueError('this ContactDetector is not fitted yet; call fit first')
        return _DetectorStream(self)


class _DetectorStream:
    def __init__(self, det: ContactDetector):
        self.det = det
        self.n_off = _check_count('n_off', det.n_off)
        self.reset()

    def reset(self) -> None:
        self.g, self.active, self.quiet = 0.0, False, 0
        self.started = self.ended = False

    def update(self, x) -> bool:
        """Feed one frame's (D,) features; returns whether it belongs to a press. ``started`` /
        ``ended`` tell whether this frame was the alarm / the first frame after the press.
        (The frames of the ``n_off`` quiet run that ends a press were reported as in the press:
        the batch :meth:`ContactDetector.in_contact` clears them afterwards.)"""
        det = self.det
        v = float(det.statistic(np.asarray(x, dtype=np.float64).reshape(1, -1))[0])
        if not np.isfinite(v):
            raise ValueError('features must be finite')
        self.started = self.ended = False
        if not self.active:
            self.g = max(0.0, self.g + v - float(det.drift))
            if self.g >= float(det.threshold_):
                self.active, self.quiet, self.g, self.started = True, 0, 0.0, True
        if self.active:
            self.quiet = self.quiet + 1 if v < float(det.off_level) else 0
            if self.quiet >= self.n_off:
                self.active, self.ended = False, True
                return False
            return True
        return False


def _cusum_alarms(z: np.ndarray, drift: float, h: float) -> int:
    g, n = 0.0, 0
    for v in z.tolist():
        g = max(0.0, g + v - drift)
        if g >= h:
            n, g = n + 1, 0.0
    return n
