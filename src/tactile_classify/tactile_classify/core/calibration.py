"""Class probabilities from the DAGSVM's pairwise SVMs, and how well calibrated they are.

The DAGSVM (``dagsvm.py``) stays the classifier: its decision is DAG elimination on the pair
scores. These estimators turn the same ``(k, P)`` pair scores (``pair_scores``; > 0 favours the
pair's lower class) into ``(k, M)`` class probabilities, fitted on held-out (validation) scores:

:class:`PairwiseCouplingCalibrator` (what libsvm's ``-b 1`` does)
    One Platt sigmoid per pair, ``r_ij(s) = 1 / (1 + exp(A_p s + B_p))`` = P(i | i or j), fitted
    by Lin, Lin & Weng's (2007) Newton method with Platt's smoothed targets on the samples of
    classes i and j, then pairwise coupling (Wu, Lin & Weng 2004, their method 2):
    ``min_p sum_i sum_{j != i} (r_ji p_i - r_ij p_j)^2`` subject to ``sum p = 1``, solved exactly
    as its (M + 1) x (M + 1) KKT linear system (the constraint ``p >= 0`` is inactive at the
    optimum, their Theorem 2; rounding below zero is clipped). Coupled over many classes the
    probabilities come out under-confident (the pairs that do not involve the true class still
    pull), so by default one more parameter is fitted on the same held-out scores: a sharpness
    ``beta``, ``p_c <- p_c^beta / sum_k p_k^beta`` (it keeps the argmax).
:class:`SoftmaxCalibrator` (the alternative)
    A softmax with one fitted temperature over a per-class aggregate of the pairwise SVMs:
    ``'margin'``, the mean signed pair score for class c against every other class (a one-vs-rest
    margin built from the pairs), or ``'votes'``, the max-wins vote count.

Fitted parameters are plain float arrays (``to_arrays`` / ``from_arrays``) so a model file can
store them as npz + json. :func:`expected_calibration_error` and :func:`reliability_curve` are the
checks (top-label, equal-width confidence bins).
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from tactile_classify.core.dagsvm import _EstimatorProtocol, pair_list

__all__ = ['PairwiseCouplingCalibrator', 'SoftmaxCalibrator', 'pair_scores', 'fit_sigmoid',
           'couple', 'class_margins', 'expected_calibration_error', 'reliability_curve',
           'negative_log_likelihood', 'calibrator_to_dict', 'calibrator_from_dict',
           'fit_calibrator', 'CALIBRATION_METHODS']


def pair_scores(model, X) -> np.ndarray:
    """(k, P) pair scores of a fitted DAGSVM, > 0 favouring each pair's lower class, for any M
    (``decision_function`` flips the sign and drops the axis when M = 2)."""
    s = np.asarray(model.decision_function(X), dtype=np.float64)
    return -s[:, None] if s.ndim == 1 else s


def _n_classes_of(n_pairs: int) -> int:
    m = int(round((1 + math.sqrt(1 + 8 * n_pairs)) / 2))
    if m * (m - 1) // 2 != n_pairs or m < 2:
        raise ValueError(f'{n_pairs} pair scores are not M(M-1)/2 for any M >= 2')
    return m


def _check_scores(S, n_pairs: int | None = None) -> np.ndarray:
    S = np.asarray(S)
    if S.ndim != 2 or not np.issubdtype(S.dtype, np.number) or np.iscomplexobj(S):
        raise ValueError(f'pair scores must be a real (k, P) array, got shape {S.shape} '
                         f'dtype {S.dtype}')
    S = S.astype(np.float64, copy=False)
    if not np.isfinite(S).all():
        raise ValueError('pair scores contain NaN or infinite values')
    if n_pairs is not None and S.shape[1] != n_pairs:
        raise ValueError(f'expected {n_pairs} pair scores per sample, got {S.shape[1]}')
    return S


def _label_indices(y, classes) -> tuple[np.ndarray, np.ndarray]:
    """(classes (M,), y as indices into classes (k,) int64); unknown labels are an error."""
    y = np.asarray(y).reshape(-1)
    classes = np.unique(y) if classes is None else np.asarray(classes)
    idx = np.searchsorted(classes, y)
    idx = np.clip(idx, 0, len(classes) - 1)
    if not np.array_equal(classes[idx], y):
        raise ValueError(f'labels not in classes: {np.setdiff1d(y, classes).tolist()}')
    if len(np.unique(classes)) != len(classes) or np.any(np.sort(classes) != classes):
        raise ValueError('classes must be sorted and unique (the DAGSVM classes_ order)')
    return classes, idx.astype(np.int64)


def _sigmoid_nll(f, t, A, B) -> float:
    z = f * A + B
    # t z + log(1 + exp(-z)) for z >= 0, (t - 1) z + log(1 + exp(z)) otherwise: never overflows
    return float(np.sum(np.where(z >= 0, t * z + np.log1p(np.exp(-np.abs(z))),
                                 (t - 1.0) * z + np.log1p(np.exp(-np.abs(z))))))


def fit_sigmoid(f, positive, *, max_iter: int = 100, min_step: float = 1e-10,
                eps: float = 1e-5) -> tuple[float, float]:
    """Platt's sigmoid ``P(positive | f) = 1 / (1 + exp(A f + B))`` by Newton's method with
    backtracking (Lin, Lin & Weng 2007; libsvm's ``sigmoid_train``).

    Args:
        f: (n,) float decision values.
        positive: (n,) bool, the sample belongs to the positive class.
        max_iter, min_step, eps: Newton iterations, smallest line-search step, gradient
            tolerance (libsvm's values).
    Returns:
        (A, B) floats; A < 0 when larger f means positive.
    """
    f = np.asarray(f, dtype=np.float64).reshape(-1)
    pos = np.asarray(positive, dtype=bool).reshape(-1)
    if f.shape != pos.shape or f.size == 0:
        raise ValueError(f'f and positive must be non-empty and equally long, got {f.shape}, '
                         f'{pos.shape}')
    n1, n0 = int(pos.sum()), int((~pos).sum())
    # Platt's targets: the prior-smoothed 0 / 1 labels keep A, B finite on separable data
    t = np.where(pos, (n1 + 1.0) / (n1 + 2.0), 1.0 / (n0 + 2.0))
    A, B = 0.0, math.log((n0 + 1.0) / (n1 + 1.0))
    fval = _sigmoid_nll(f, t, A, B)
    sigma = 1e-12
    for _ in range(int(max_iter)):
        z = f * A + B
        e = np.exp(-np.abs(z))
        p = np.where(z >= 0, e / (1.0 + e), 1.0 / (1.0 + e))     # 1 / (1 + exp(z))
        q = 1.0 - p
        d2 = p * q
        h11 = sigma + float(np.sum(f * f * d2))
        h22 = sigma + float(np.sum(d2))
        h21 = float(np.sum(f * d2))
        d1 = t - p
        g1, g2 = float(np.sum(f * d1)), float(np.sum(d1))
        if abs(g1) < eps and abs(g2) < eps:
            break
        det = h11 * h22 - h21 * h21
        dA = -(h22 * g1 - h21 * g2) / det
        dB = -(-h21 * g1 + h11 * g2) / det
        gd = g1 * dA + g2 * dB
        step = 1.0
        while step >= min_step:
            newA, newB = A + step * dA, B + step * dB
            newf = _sigmoid_nll(f, t, newA, newB)
            if newf < fval + 1e-4 * step * gd:
                A, B, fval = newA, newB, newf
                break
            step /= 2.0
        if step < min_step:
            break
    return float(A), float(B)


def couple(R: np.ndarray) -> np.ndarray:
    """Pairwise coupling (Wu, Lin & Weng 2004, method 2) of pairwise probabilities.

    Args:
        R: (k, M, M) float, ``R[:, i, j]`` = P(i | i or j) for i != j
            (``R[:, j, i] = 1 - R[:, i, j]``; the diagonal is ignored), each in (0, 1).
    Returns:
        (k, M) float64 class probabilities, each row >= 0 summing to 1: the minimiser of
        ``sum_i sum_{j != i} (R_ji p_i - R_ij p_j)^2`` on ``sum p = 1``.
    """
    R = np.asarray(R, dtype=np.float64)
    k, M = R.shape[0], R.shape[1]
    off = ~np.eye(M, dtype=bool)
    Rt = np.swapaxes(R, 1, 2)                      # Rt[:, i, j] = R[:, j, i]
    Q = np.where(off, -Rt * R, 0.0)                # Q_ij = -r_ji r_ij
    Q[:, np.arange(M), np.arange(M)] = np.sum(np.where(off, Rt * Rt, 0.0), axis=2)   # sum_j r_ji^2
    # KKT system [[Q, 1], [1^T, 0]] [p; b] = [0; 1]: Q is positive semi-definite with a 1-D
    # null space at most (consistent r), and the constraint row makes the system regular
    K = np.zeros((k, M + 1, M + 1))
    K[:, :M, :M] = Q
    K[:, :M, M] = 1.0
    K[:, M, :M] = 1.0
    rhs = np.zeros((k, M + 1, 1))
    rhs[:, M, 0] = 1.0
    p = np.linalg.solve(K, rhs)[:, :M, 0]
    p = np.clip(p, 0.0, None)
    return p / p.sum(axis=1, keepdims=True)


def class_margins(S: np.ndarray, n_classes: int, aggregate: str = 'margin') -> np.ndarray:
    """Per-class aggregates of pair scores.

    Args:
        S: (k, P) pair scores (> 0 favours the lower class).
        n_classes: M.
        aggregate: ``'margin'`` (mean over j != c of the pair score oriented towards c) or
            ``'votes'`` (number of pairs c wins).
    Returns:
        (k, M) float64.
    """
    pairs = pair_list(n_classes)
    k = S.shape[0]
    out = np.zeros((k, n_classes))
    if aggregate == 'margin':
        for p, (i, j) in enumerate(pairs.tolist()):
            out[:, i] += S[:, p]
            out[:, j] -= S[:, p]
        return out / max(n_classes - 1, 1)
    if aggregate == 'votes':
        for p, (i, j) in enumerate(pairs.tolist()):
            out[:, i] += S[:, p] > 0
            out[:, j] += S[:, p] <= 0
        return out
    raise ValueError(f"aggregate must be 'margin' or 'votes', got {aggregate!r}")


def _power(p: np.ndarray, beta: float) -> np.ndarray:
    """Rows of ``p ** beta`` renormalised (in log space, so tiny probabilities do not underflow)."""
    return _softmax(beta * np.log(np.maximum(p, 1e-300)))


def _softmax(Z: np.ndarray) -> np.ndarray:
    Z = Z - Z.max(axis=1, keepdims=True)
    E = np.exp(Z)
    return E / E.sum(axis=1, keepdims=True)


def negative_log_likelihood(proba, y_idx, *, floor: float = 1e-12) -> float:
    """Mean ``-log p[true class]`` over samples (probabilities floored at ``floor``)."""
    proba = np.asarray(proba, dtype=np.float64)
    y_idx = np.asarray(y_idx, dtype=np.int64)
    return float(-np.mean(np.log(np.maximum(proba[np.arange(len(y_idx)), y_idx], floor))))


class _Calibrator(_EstimatorProtocol):
    """Shared checks: classes_, n_pairs_, predict."""

    def _prepare_fit(self, S, y):
        S = _check_scores(S)
        if S.shape[0] != np.asarray(y).reshape(-1).shape[0]:
            raise ValueError(f'{S.shape[0]} score rows but {np.asarray(y).size} labels')
        classes, y_idx = _label_indices(y, self.classes)
        M = len(classes)
        if M < 2 or S.shape[1] != M * (M - 1) // 2:
            raise ValueError(f'{M} classes need {M * (M - 1) // 2} pair scores, got {S.shape[1]}')
        self.classes_ = classes
        self.n_pairs_ = S.shape[1]
        return S, y_idx

    def _check_fitted(self):
        if not hasattr(self, 'classes_'):
            raise ValueError(f'this {type(self).__name__} is not fitted yet; call fit first')

    def predict(self, S) -> np.ndarray:
        """(k, P) pair scores -> (k,) labels of the most probable class (not the DAG decision:
        use the DAGSVM's ``predict`` for that)."""
        return self.classes_[np.argmax(self.predict_proba(S), axis=1)]

    def score(self, S, y, sample_weight=None) -> float:
        return super().score(S, y, sample_weight)


class PairwiseCouplingCalibrator(_Calibrator):
    """Platt sigmoids per pair + Wu-Lin-Weng coupling (libsvm's multi-class probabilities).

    Parameters (keyword only):
        classes: the DAGSVM's ``classes_`` (sorted); ``None``: the labels seen in ``fit``.
        min_prob: pairwise probabilities are clipped to ``[min_prob, 1 - min_prob]`` (libsvm: 1e-7).
        max_iter: Newton iterations per sigmoid.

        sharpen: also fit the sharpness ``beta`` (else ``beta_ = 1``: libsvm's coupling as is).

    Fitted attributes:
        classes_ (M,); A_, B_ (P,) float64 sigmoid parameters per pair (``pair_list`` order);
        n_fit_ (P,) int64 samples each sigmoid was fitted on; beta_ (float) sharpness.
    """

    _param_names = ('classes', 'min_prob', 'max_iter', 'sharpen')

    def __init__(self, *, classes=None, min_prob=1e-7, max_iter=100, sharpen=True):
        self.classes = classes
        self.min_prob = min_prob
        self.max_iter = max_iter
        self.sharpen = sharpen

    def fit(self, S, y):
        """S (k, P) held-out pair scores, y (k,) their labels. A pair with no samples of one of
        its classes keeps A = 0 and the prior log-ratio as B (probability from class counts)."""
        S, y_idx = self._prepare_fit(S, y)
        pairs = pair_list(len(self.classes_))
        P = len(pairs)
        self.A_, self.B_ = np.zeros(P), np.zeros(P)
        self.n_fit_ = np.zeros(P, dtype=np.int64)
        for p, (i, j) in enumerate(pairs.tolist()):
            rows = (y_idx == i) | (y_idx == j)
            self.n_fit_[p] = int(rows.sum())
            if not rows.any():
                continue
            self.A_[p], self.B_[p] = fit_sigmoid(S[rows, p], y_idx[rows] == i,
                                                 max_iter=self.max_iter)
        self.beta_ = 1.0
        if self.sharpen:
            coupled = couple(self.pairwise_proba(S))
            self.beta_ = float(10.0 ** _golden_min(
                lambda lb: negative_log_likelihood(_power(coupled, 10.0 ** lb), y_idx), -1.0, 1.0))
        return self

    def pairwise_proba(self, S) -> np.ndarray:
        """(k, P) -> (k, M, M) with [:, i, j] = P(i | i or j), clipped to
        [min_prob, 1 - min_prob]."""
        self._check_fitted()
        S = _check_scores(S, self.n_pairs_)
        M = len(self.classes_)
        pairs = pair_list(M)
        z = S * self.A_ + self.B_
        r = np.where(z >= 0, np.exp(-np.abs(z)) / (1.0 + np.exp(-np.abs(z))),
                     1.0 / (1.0 + np.exp(-np.abs(z))))
        r = np.clip(r, self.min_prob, 1.0 - self.min_prob)
        R = np.full((S.shape[0], M, M), 0.5)
        R[:, pairs[:, 0], pairs[:, 1]] = r
        R[:, pairs[:, 1], pairs[:, 0]] = 1.0 - r
        return R

    def predict_proba(self, S) -> np.ndarray:
        """(k, P) pair scores -> (k, M) class probabilities (rows sum to 1)."""
        p = couple(self.pairwise_proba(S))
        return p if self.beta_ == 1.0 else _power(p, self.beta_)

    def to_arrays(self) -> dict:
        """Plain arrays for a model file: classes, A, B, n_fit, min_prob, beta."""
        self._check_fitted()
        return {'classes': self.classes_.copy(), 'A': self.A_.copy(), 'B': self.B_.copy(),
                'n_fit': self.n_fit_.copy(), 'min_prob': np.float64(self.min_prob),
                'beta': np.float64(self.beta_)}

    @classmethod
    def from_arrays(cls, classes, A, B, n_fit=None, min_prob=1e-7,
                    beta=1.0) -> 'PairwiseCouplingCalibrator':
        classes = np.asarray(classes)
        A, B = np.asarray(A, dtype=np.float64), np.asarray(B, dtype=np.float64)
        M = len(classes)
        P = M * (M - 1) // 2
        finite = np.isfinite(A).all() and np.isfinite(B).all()
        if A.shape != (P,) or B.shape != (P,) or not finite:
            raise ValueError(f'{M} classes need finite A, B of shape ({P},), got {A.shape}, '
                             f'{B.shape}')
        if not (math.isfinite(float(beta)) and float(beta) > 0):
            raise ValueError(f'beta must be a positive finite number, got {beta!r}')
        c = cls(classes=classes, min_prob=float(min_prob), sharpen=float(beta) != 1.0)
        c.classes_, c.A_, c.B_, c.n_pairs_ = classes, A, B, P
        c.beta_ = float(beta)
        c.n_fit_ = np.zeros(P, dtype=np.int64) if n_fit is None else \
            np.asarray(n_fit, dtype=np.int64)
        return c


def _golden_min(fun, lo: float, hi: float, iters: int = 80) -> float:
    """Minimiser of a unimodal ``fun`` on [lo, hi] by golden-section search (deterministic)."""
    g = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = lo, hi
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = fun(c), fun(d)
    for _ in range(iters):
        if fc <= fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = fun(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = fun(d)
    return 0.5 * (a + b)


class SoftmaxCalibrator(_Calibrator):
    """``softmax(u / T)`` over per-class aggregates ``u`` of the pair scores, T fitted by
    minimising the held-out negative log-likelihood.

    Parameters (keyword only):
        classes: as :class:`PairwiseCouplingCalibrator`.
        aggregate: ``'margin'`` or ``'votes'`` (:func:`class_margins`).
        log10_T_range: the search interval of log10 T (golden-section search).

    Fitted attributes:
        classes_ (M,); temperature_ (float); scale_ (float): the aggregates' RMS on the fit set,
        T is relative to it (so the search range does not depend on the units of the scores).
    """

    _param_names = ('classes', 'aggregate', 'log10_T_range')

    def __init__(self, *, classes=None, aggregate='margin', log10_T_range=(-3.0, 3.0)):
        self.classes = classes
        self.aggregate = aggregate
        self.log10_T_range = log10_T_range

    def fit(self, S, y):
        """S (k, P) held-out pair scores, y (k,) labels."""
        S, y_idx = self._prepare_fit(S, y)
        U = class_margins(S, len(self.classes_), self.aggregate)
        rms = float(np.sqrt(np.mean(U * U)))
        self.scale_ = rms if rms > 0 else 1.0
        Un = U / self.scale_
        lo, hi = (float(v) for v in self.log10_T_range)
        best = _golden_min(lambda lt: negative_log_likelihood(_softmax(Un / 10.0 ** lt), y_idx),
                           lo, hi)
        self.temperature_ = float(10.0 ** best)
        return self

    def predict_proba(self, S) -> np.ndarray:
        """(k, P) pair scores -> (k, M) class probabilities."""
        self._check_fitted()
        S = _check_scores(S, self.n_pairs_)
        U = class_margins(S, len(self.classes_), self.aggregate)
        return _softmax(U / (self.scale_ * self.temperature_))

    def to_arrays(self) -> dict:
        self._check_fitted()
        return {'classes': self.classes_.copy(), 'temperature': np.float64(self.temperature_),
                'scale': np.float64(self.scale_), 'aggregate': np.str_(self.aggregate)}

    @classmethod
    def from_arrays(cls, classes, temperature, scale, aggregate='margin') -> 'SoftmaxCalibrator':
        classes = np.asarray(classes)
        for name, v in (('temperature', temperature), ('scale', scale)):
            if not (isinstance(float(v), float) and math.isfinite(float(v)) and float(v) > 0):
                raise ValueError(f'{name} must be a positive finite number, got {v!r}')
        c = cls(classes=classes, aggregate=str(aggregate))
        M = len(classes)
        c.classes_, c.n_pairs_ = classes, M * (M - 1) // 2
        c.temperature_, c.scale_ = float(temperature), float(scale)
        return c


def _check_proba(proba, y_idx) -> tuple[np.ndarray, np.ndarray]:
    proba = np.asarray(proba, dtype=np.float64)
    y_idx = np.asarray(y_idx).reshape(-1)
    if proba.ndim != 2 or proba.shape[0] != y_idx.shape[0] or proba.shape[0] == 0:
        raise ValueError(f'proba must be (k, M) with one row per label, got {proba.shape} for '
                         f'{y_idx.shape[0]} labels')
    if not np.issubdtype(y_idx.dtype, np.integer) or y_idx.min() < 0 \
            or y_idx.max() >= proba.shape[1]:
        raise ValueError('labels must be class indices in [0, M)')
    return proba, y_idx.astype(np.int64)


def reliability_curve(proba, y_idx, *, n_bins: int = 15) -> dict:
    """Top-label reliability: accuracy against confidence in equal-width bins.

    Args:
        proba: (k, M) class probabilities; y_idx: (k,) true class indices.
        n_bins: bins on [0, 1]; bin b holds confidences in (b / n, (b + 1) / n] (bin 0 also 0).
    Returns:
        dict of (n_bins,) arrays: 'edges' (n_bins + 1,), 'count' (int64), 'confidence' (mean
        top probability, NaN where empty), 'accuracy' (fraction with argmax == truth, NaN where
        empty).
    """
    proba, y_idx = _check_proba(proba, y_idx)
    if isinstance(n_bins, bool) or not isinstance(n_bins, numbers.Integral) or n_bins < 1:
        raise ValueError(f'n_bins must be an integer >= 1, got {n_bins!r}')
    conf = proba.max(axis=1)
    correct = np.argmax(proba, axis=1) == y_idx
    b = np.clip(np.ceil(conf * n_bins).astype(np.int64) - 1, 0, n_bins - 1)
    count = np.bincount(b, minlength=n_bins)
    with np.errstate(invalid='ignore', divide='ignore'):
        mean_conf = np.bincount(b, weights=conf, minlength=n_bins) / count
        acc = np.bincount(b, weights=correct.astype(np.float64), minlength=n_bins) / count
    return {'edges': np.linspace(0.0, 1.0, n_bins + 1), 'count': count,
            'confidence': np.where(count > 0, mean_conf, np.nan),
            'accuracy': np.where(count > 0, acc, np.nan)}


def expected_calibration_error(proba, y_idx, *, n_bins: int = 15) -> float:
    """Top-label ECE: ``sum_b (n_b / n) |accuracy_b - confidence_b|`` over the bins of
    :func:`reliability_curve` (0 = perfectly calibrated; 1 at worst)."""
    c = reliability_curve(proba, y_idx, n_bins=n_bins)
    used = c['count'] > 0
    w = c['count'][used] / c['count'].sum()
    return float(np.sum(w * np.abs(c['accuracy'][used] - c['confidence'][used])))


#: ``method`` of a calibrator stored in a model file
CALIBRATION_METHODS = {'pairwise_coupling': PairwiseCouplingCalibrator,
                       'softmax': SoftmaxCalibrator}


def calibrator_to_dict(calibrator) -> dict:
    """A fitted calibrator as JSON-ready plain values (the model file's ``calibration``):
    ``{'method': 'pairwise_coupling', 'A': [...], 'B': [...], 'n_fit': [...], 'min_prob',
    'beta'}`` or ``{'method': 'softmax', 'temperature', 'scale', 'aggregate'}``; the classes are
    the model's, not repeated. Floats round-trip exactly through JSON."""
    a = calibrator.to_arrays()
    if isinstance(calibrator, PairwiseCouplingCalibrator):
        return {'method': 'pairwise_coupling', 'A': a['A'].tolist(), 'B': a['B'].tolist(),
                'n_fit': a['n_fit'].tolist(), 'min_prob': float(a['min_prob']),
                'beta': float(a['beta'])}
    if isinstance(calibrator, SoftmaxCalibrator):
        return {'method': 'softmax', 'temperature': float(a['temperature']),
                'scale': float(a['scale']), 'aggregate': str(a['aggregate'])}
    raise ValueError(f'cannot store a {type(calibrator).__name__}')


def calibrator_from_dict(data: dict, classes):
    """The inverse of :func:`calibrator_to_dict` for a model of ``classes`` (its ``classes_``);
    ValueError naming the field and the problem (wrong method, missing or unknown fields, sizes
    that do not fit that many classes)."""
    method = data.get('method')
    fields = {'pairwise_coupling': {'method', 'A', 'B', 'n_fit', 'min_prob', 'beta'},
              'softmax': {'method', 'temperature', 'scale', 'aggregate'}}
    if method not in fields:
        raise ValueError(f'calibration method must be one of {sorted(fields)}, got {method!r}')
    missing, unknown = fields[method] - set(data), set(data) - fields[method]
    if missing:
        raise ValueError(f'calibration ({method}): missing field(s) {sorted(missing)}')
    if unknown:
        raise ValueError(f'calibration ({method}): unknown field(s) {sorted(unknown)}')
    classes = np.asarray(classes)
    if method == 'pairwise_coupling':
        n_pairs = len(classes) * (len(classes) - 1) // 2
        for name in ('A', 'B', 'n_fit'):
            if np.shape(data[name]) != (n_pairs,):
                raise ValueError(f'calibration {name} has {np.size(data[name])} entries; '
                                 f'{len(classes)} classes need one per pair, {n_pairs}')
        mp = float(data['min_prob'])
        if not 0 < mp < 0.5:
            raise ValueError(f'calibration min_prob must lie in (0, 0.5), got {mp!r}')
        return PairwiseCouplingCalibrator.from_arrays(classes, data['A'], data['B'],
                                                      np.asarray(data['n_fit'], dtype=np.int64),
                                                      mp, data['beta'])
    if data['aggregate'] not in ('margin', 'votes'):
        raise ValueError(f"calibration aggregate must be 'margin' or 'votes', got "
                         f"{data['aggregate']!r}")
    return SoftmaxCalibrator.from_arrays(classes, data['temperature'], data['scale'],
                                         data['aggregate'])


def fit_calibrator(method: str, dev_model_scores, y_val, classes):
    """Fit a calibrator of ``method`` ('pairwise_coupling' or 'softmax') on held-out pair scores
    (libsvm's recipe: the scores of a model trained without the validation set, the fitted
    sigmoids then applied to the final model's scores)."""
    if method not in CALIBRATION_METHODS:
        raise ValueError(f'calibration method must be one of {sorted(CALIBRATION_METHODS)}, '
                         f'got {method!r}')
    return CALIBRATION_METHODS[method](classes=np.asarray(classes)).fit(dev_model_scores, y_val)
