"""Soft-margin linear DAGSVM (Platt, Cristianini & Shawe-Taylor 2000), as used by the paper.

One binary soft-margin SVM per unordered pair of classes (i, j), i < j, trained on the samples of
those two classes only, with the classic objective of the paper's eq. (2):

    min_{w, b}  1/2 w^T w + C sum_t max(0, 1 - l_t (w^T x_t + b))      (hinge loss, bias NOT regularised)

The same C is used for every pair. The binary problems are solved exactly in the dual by SMO with
second-order working-set selection (Fan, Chen & Lin 2005 -- the libsvm algorithm), compiled with
numba, on a linear Gram matrix computed once with BLAS and sliced per pair. The Gram matrix does not
depend on C, so one Gram serves a whole C grid (warm-started from the previous, smaller C, whose
solution stays feasible because the box [0, C] only grows). SMO stops at libsvm's KKT tolerance
(tol = 1e-3) or after ``max_iter`` iterations per pair and C; ``converged_`` records which (the cap
binds only for large C on non-separable, low-dimensional features).

Prediction is DAG list elimination: the candidate list starts as all M classes in ``classes_`` order;
the classifier for (first, last) is evaluated and the loser removed, M - 1 times. Because only the
ends of the list are ever removed, the candidates are always a contiguous range [lo, hi] of class
indices: two integers per sample (a numba loop doing M - 1 dot products per sample in ``predict``;
a vectorised lo/hi update over samples in ``dag_from_scores``).

Sign convention (same as ``sklearn.svm.SVC(decision_function_shape='ovo')``): pair p = (i, j) with
i < j in the order (0, 1), (0, 2), ..., (0, M-1), (1, 2), ..., (M-2, M-1) over ``classes_``; a positive
score favours class i (the lower index), a negative one class j.
"""

from __future__ import annotations

import numbers

import numba
import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin

# libsvm's TAU: guards the second-order step when two Gram rows are identical.
_TAU = 1e-12


def pair_list(n_classes: int) -> np.ndarray:
    """The DAGSVM pair order over class indices.

    Returns:
        (P, 2) int64, P = M(M-1)/2, rows (i, j) with i < j, lexicographic.
    """
    if n_classes < 2:
        raise ValueError(f'need at least 2 classes, got {n_classes}')
    i, j = np.triu_indices(n_classes, k=1)
    return np.stack([i, j], axis=1).astype(np.int64)


def pair_index_matrix(n_classes: int) -> np.ndarray:
    """(M, M) int64 table: entry [i, j] (i < j) is the row of (i, j) in ``pair_list``; -1 elsewhere."""
    table = -np.ones((n_classes, n_classes), dtype=np.int64)
    pairs = pair_list(n_classes)
    table[pairs[:, 0], pairs[:, 1]] = np.arange(len(pairs))
    return table


@numba.njit(cache=True, nogil=True)
def _smo(K, idx, ybin, C, alpha, grad, tol, max_iter):
    """libsvm's SMO (WSS2) for one binary problem on rows/cols ``idx`` of Gram ``K``.

    ``alpha`` (n,) and ``grad`` (n,) = Q alpha - 1 are updated in place (warm start).
    Returns (rho, n_iter, converged); the decision function is sum_t alpha_t y_t K(x_t, x) - rho.
    """
    n = idx.shape[0]
    it = 0
    converged = False
    while it < max_iter:
        # select i: maximal violating "up" index
        gmax = -np.inf
        i = -1
        for t in range(n):
            if ybin[t] > 0:
                if alpha[t] < C and -grad[t] >= gmax:
                    gmax = -grad[t]
                    i = t
            else:
                if alpha[t] > 0 and grad[t] >= gmax:
                    gmax = grad[t]
                    i = t
        gmax2 = -np.inf
        j = -1
        obj_min = np.inf
        if i >= 0:
            ki = idx[i]
            kii = K[ki, ki]
            for t in range(n):
                kt = idx[t]
                qit = ybin[i] * ybin[t] * K[ki, kt]
                if ybin[t] > 0:
                    if alpha[t] > 0:
                        gd = gmax + grad[t]
                        if grad[t] >= gmax2:
                            gmax2 = grad[t]
                        if gd > 0:
                            quad = kii + K[kt, kt] - 2.0 * ybin[i] * qit
                            if quad <= 0:
                                quad = _TAU
                            obj = -(gd * gd) / quad
                            if obj <= obj_min:
                                j = t
                                obj_min = obj
                else:
                    if alpha[t] < C:
                        gd = gmax - grad[t]
                        if -grad[t] >= gmax2:
                            gmax2 = -grad[t]
                        if gd > 0:
                            quad = kii + K[kt, kt] + 2.0 * ybin[i] * qit
                            if quad <= 0:
                                quad = _TAU
                            obj = -(gd * gd) / quad
                            if obj <= obj_min:
                                j = t
                                obj_min = obj
        if i < 0 or j < 0 or gmax + gmax2 < tol:
            converged = True
            break
        it += 1
        ki = idx[i]
        kj = idx[j]
        qij = ybin[i] * ybin[j] * K[ki, kj]
        ai_old = alpha[i]
        aj_old = alpha[j]
        if ybin[i] != ybin[j]:
            quad = K[ki, ki] + K[kj, kj] + 2.0 * qij
            if quad <= 0:
                quad = _TAU
            delta = (-grad[i] - grad[j]) / quad
            diff = alpha[i] - alpha[j]
            alpha[i] += delta
            alpha[j] += delta
            if diff > 0:
                if alpha[j] < 0:
                    alpha[j] = 0.0
                    alpha[i] = diff
            else:
                if alpha[i] < 0:
                    alpha[i] = 0.0
                    alpha[j] = -diff
            if diff > 0:
                if alpha[i] > C:
                    alpha[i] = C
                    alpha[j] = C - diff
            else:
                if alpha[j] > C:
                    alpha[j] = C
                    alpha[i] = C + diff
        else:
            quad = K[ki, ki] + K[kj, kj] - 2.0 * qij
            if quad <= 0:
                quad = _TAU
            delta = (grad[i] - grad[j]) / quad
            s = alpha[i] + alpha[j]
            alpha[i] -= delta
            alpha[j] += delta
            if s > C:
                if alpha[i] > C:
                    alpha[i] = C
                    alpha[j] = s - C
            else:
                if alpha[j] < 0:
                    alpha[j] = 0.0
                    alpha[i] = s
            if s > C:
                if alpha[j] > C:
                    alpha[j] = C
                    alpha[i] = s - C
            else:
                if alpha[i] < 0:
                    alpha[i] = 0.0
                    alpha[j] = s
        dai = alpha[i] - ai_old
        daj = alpha[j] - aj_old
        for t in range(n):
            kt = idx[t]
            grad[t] += ybin[t] * (ybin[i] * K[ki, kt] * dai + ybin[j] * K[kj, kt] * daj)
    # bias: average of y_t G_t over free SVs, else the middle of the feasible interval
    ub = np.inf
    lb = -np.inf
    n_free = 0
    s_free = 0.0
    for t in range(n):
        yg = ybin[t] * grad[t]
        if alpha[t] >= C:
            if ybin[t] < 0:
                ub = min(ub, yg)
            else:
                lb = max(lb, yg)
        elif alpha[t] <= 0:
            if ybin[t] > 0:
                ub = min(ub, yg)
            else:
                lb = max(lb, yg)
        else:
            n_free += 1
            s_free += yg
    rho = s_free / n_free if n_free > 0 else (ub + lb) / 2.0
    return rho, it, converged


@numba.njit(cache=True, nogil=True)
def _solve_pairs(K, y, pairs, C, alpha, grad, tol, max_iter):
    """All pairwise problems at one C, warm-started from (and updating) ``alpha``/``grad``.

    Args:
        K: (n, n) float64 Gram matrix of the standardised training samples.
        y: (n,) int64 class indices 0..M-1.
        pairs: (P, 2) int64 class-index pairs (i < j).
        C: float > 0.
        alpha, grad: (P, n) float64 solver state per pair (entries outside the pair unused);
            start from alpha = 0, grad = -1. A solution for a smaller C is a valid start.
    Returns:
        dual (P, n) float64 signed dual coefficients alpha_t * l_t (zero outside the pair),
        intercept (P,) float64, n_iter (P,) int64, converged (P,) bool.
    """
    n = K.shape[0]
    P = pairs.shape[0]
    dual = np.zeros((P, n))
    intercept = np.zeros(P)
    n_iter = np.zeros(P, dtype=np.int64)
    conv = np.zeros(P, dtype=np.bool_)
    for p in range(P):
        ci = pairs[p, 0]
        cj = pairs[p, 1]
        m = 0
        for t in range(n):
            if y[t] == ci or y[t] == cj:
                m += 1
        idx = np.empty(m, dtype=np.int64)
        ybin = np.empty(m)
        m = 0
        for t in range(n):
            if y[t] == ci or y[t] == cj:
                idx[m] = t
                ybin[m] = 1.0 if y[t] == ci else -1.0
                m += 1
        a = np.empty(m)
        g = np.empty(m)
        for t in range(m):
            a[t] = alpha[p, idx[t]]
            g[t] = grad[p, idx[t]]
        rho, it, ok = _smo(K, idx, ybin, C, a, g, tol, max_iter)
        for t in range(m):
            alpha[p, idx[t]] = a[t]
            grad[p, idx[t]] = g[t]
            dual[p, idx[t]] = a[t] * ybin[t]
        intercept[p] = -rho
        n_iter[p] = it
        conv[p] = ok
    return dual, intercept, n_iter, conv


@numba.njit(cache=True, nogil=True)
def _dag_linear(X, W, b, table):
    """DAG list elimination with linear pair scores W[p] . x + b[p], M - 1 dot products per sample.

    X (k, d) float64, W (P, d) float64, b (P,) float64, table (M, M) int64 from pair_index_matrix.
    Returns winner (k,) int64 class index, evaluated (k, M-1) int64 pair indices in order.
    """
    k, d = X.shape
    M = table.shape[0]
    winner = np.empty(k, dtype=np.int64)
    evaluated = np.empty((k, M - 1), dtype=np.int64)
    for s in range(k):
        lo = 0
        hi = M - 1
        for step in range(M - 1):
            p = table[lo, hi]
            evaluated[s, step] = p
            acc = b[p]
            for f in range(d):
                acc += W[p, f] * X[s, f]
            if acc > 0:
                hi -= 1
            else:
                lo += 1
        winner[s] = lo
    return winner, evaluated


def dag_from_scores(scores: np.ndarray, n_classes: int) -> np.ndarray:
    """DAG list elimination on precomputed pair scores (k, P) (columns in ``pair_list`` order,
    > 0 favours the lower class) -> (k,) int64 class indices. Reads M - 1 columns per sample."""
    table = pair_index_matrix(n_classes)
    k = scores.shape[0]
    rows = np.arange(k)
    lo = np.zeros(k, dtype=np.int64)
    hi = np.full(k, n_classes - 1, dtype=np.int64)
    for _ in range(n_classes - 1):
        first_wins = scores[rows, table[lo, hi]] > 0
        hi = np.where(first_wins, hi - 1, hi)
        lo = np.where(first_wins, lo, lo + 1)
    return lo


def _check_X(X, name='X') -> np.ndarray:
    X = np.asarray(X)
    if X.ndim != 2:
        raise ValueError(f'{name} must be a 2-D array (n_samples, n_features), got shape {X.shape}')
    if not np.issubdtype(X.dtype, np.number) or np.iscomplexobj(X):
        raise ValueError(f'{name} must be real numeric, got dtype {X.dtype}')
    X = X.astype(np.float64, copy=False)
    if not np.all(np.isfinite(X)):
        raise ValueError(f'{name} contains NaN or infinite values')
    return X


def _check_Xy(X, y):
    X = _check_X(X)
    y = np.asarray(y)
    if y.ndim != 1 or y.shape[0] != X.shape[0]:
        raise ValueError(f'y must have shape ({X.shape[0]},) to match X, got {y.shape}')
    if X.shape[0] == 0:
        raise ValueError('empty training set: X has 0 samples')
    if X.shape[1] == 0:
        raise ValueError('X has 0 features')
    classes, y_idx = np.unique(y, return_inverse=True)
    if len(classes) < 2:
        raise ValueError(f'training set has only one class ({classes.tolist()}); need at least 2')
    return X, classes, y_idx.astype(np.int64)


def _standardisation(X, standardize: bool):
    """Per-feature mean and scale (training std; 1 where std is ~0, i.e. a constant feature)."""
    d = X.shape[1]
    if not standardize:
        return np.zeros(d), np.ones(d)
    mean = X.mean(axis=0)
    std = X.std(axis=0)
    # a feature constant on the training set carries no information; keep it unscaled
    scale = np.where(std > 1e-12 * max(1.0, float(np.max(np.abs(mean)))), std, 1.0)
    return mean, scale


class _Path:
    """Standardisation, Gram matrix and warm-started SMO state for one training set.

    ``solve(C)`` must be called with non-decreasing C (a solution for a smaller C is a feasible
    start for a larger one, never the reverse).
    """

    def __init__(self, X, y, *, standardize, tol, max_iter):
        X, self.classes, self.y_idx = _check_Xy(X, y)
        self.mean, self.scale = _standardisation(X, standardize)
        self.Xs = (X - self.mean) / self.scale
        # the kernel does not depend on C: one BLAS product serves the whole grid
        self.K = self.Xs @ self.Xs.T
        self.pairs = pair_list(len(self.classes))
        self.alpha = np.zeros((len(self.pairs), len(X)))
        self.grad = -np.ones((len(self.pairs), len(X)))
        self.tol, self.max_iter, self.standardize = float(tol), int(max_iter), standardize
        self.last_C = 0.0

    def solve(self, C):
        """-> dual (P, n) signed alphas, intercept (P,), n_iter (P,), converged (P,)."""
        if C < self.last_C:
            raise ValueError(f'C must be visited in ascending order ({C} after {self.last_C})')
        self.last_C = C
        return _solve_pairs(self.K, self.y_idx, self.pairs, float(C), self.alpha, self.grad,
                            self.tol, self.max_iter)

    def model(self, C, dual, intercept, n_iter, conv) -> 'DAGSVM':
        model = DAGSVM(C=float(C), standardize=self.standardize, tol=self.tol,
                       max_iter=self.max_iter)
        model.classes_ = self.classes
        model.pairs_ = self.pairs.copy()
        # w_p = sum_t alpha_t l_t x_t, in standardised feature space
        model.coef_ = dual @ self.Xs
        model.intercept_ = intercept
        model.mean_ = self.mean.copy()
        model.scale_ = self.scale.copy()
        model.n_features_in_ = self.Xs.shape[1]
        model.n_iter_ = n_iter
        model.converged_ = conv
        return model


def _check_C_values(C_values) -> np.ndarray:
    C_values = np.asarray(C_values, dtype=np.float64).reshape(-1)
    if C_values.size == 0 or not np.all(np.isfinite(C_values)) or np.any(C_values <= 0):
        raise ValueError(f'C values must be positive and finite, got {C_values.tolist()}')
    return C_values


def iter_fit_path(X, y, C_values, *, standardize=True, tol=1e-3, max_iter=20_000):
    """Fit one DAGSVM per C, in ascending C, from a single Gram matrix, warm-starting each C from the
    previous solution. A generator, so a caller can stop early without paying for the larger C.

    Args:
        X: (k, d) float training features (any units; standardised here if ``standardize``).
        y: (k,) labels (any sortable values; at least two distinct).
        C_values: sequence of positive floats (any order; visited ascending).
    Yields:
        fitted DAGSVM models in ascending C.
    """
    C_values = _check_C_values(C_values)
    path = _Path(X, y, standardize=standardize, tol=tol, max_iter=max_iter)
    for C in np.sort(C_values):
        yield path.model(C, *path.solve(C))


def fit_path(X, y, C_values, *, standardize=True, tol=1e-3, max_iter=20_000) -> list['DAGSVM']:
    """``iter_fit_path`` collected into a list in the order of ``C_values``."""
    C_values = np.asarray(C_values, dtype=np.float64).reshape(-1)
    models = list(iter_fit_path(X, y, C_values, standardize=standardize, tol=tol,
                                max_iter=max_iter))
    order = np.argsort(C_values, kind='stable')
    out = [None] * len(models)
    for model, pos in zip(models, order):
        out[pos] = model
    return out


class DAGSVM(ClassifierMixin, BaseEstimator):
    """Linear soft-margin DAGSVM.

    Parameters:
        C: float > 0, soft-margin penalty, shared by every pair.
        standardize: fit a per-feature mean/std on the training data and apply it before the SVMs
            (SBHE DC rows are ~sqrt(32) times larger than the others; raw taxels are not).
        tol: SMO stopping tolerance on the maximal KKT violation (libsvm's eps).
        max_iter: SMO iteration cap per pair (per C); ``converged_`` records whether it was hit.

    Fitted attributes:
        classes_ (M,): sorted labels; pairs_ (P, 2) int64 class indices; coef_ (P, d) float64 and
        intercept_ (P,) float64 act on standardised features (x - mean_) / scale_; mean_, scale_ (d,)
        float64; n_iter_ (P,) int64; converged_ (P,) bool.
    """

    def __init__(self, C=1.0, standardize=True, tol=1e-3, max_iter=20_000):
        self.C = C
        self.standardize = standardize
        self.tol = tol
        self.max_iter = max_iter

    def fit(self, X, y):
        """Train all M(M-1)/2 pairwise SVMs. X (k, d) float, y (k,) labels."""
        if not isinstance(self.C, numbers.Real) or not np.isfinite(self.C) or self.C <= 0:
            raise ValueError(f'C must be a positive finite number, got {self.C!r}')
        fitted = fit_path(X, y, [self.C], standardize=self.standardize, tol=self.tol,
                          max_iter=self.max_iter)[0]
        for name in ('classes_', 'pairs_', 'coef_', 'intercept_', 'mean_', 'scale_',
                     'n_features_in_', 'n_iter_', 'converged_'):
            setattr(self, name, getattr(fitted, name))
        return self

    def _check_fitted_X(self, X) -> np.ndarray:
        if not hasattr(self, 'coef_'):
            raise ValueError('this DAGSVM is not fitted yet; call fit() first')
        X = _check_X(X)
        if X.shape[1] != self.coef_.shape[1]:
            raise ValueError(f'feature count mismatch: model expects {self.coef_.shape[1]} features, '
                             f'X has {X.shape[1]}')
        return X

    def decision_function(self, X) -> np.ndarray:
        """All pairwise scores. X (k, d) -> (k, P) float64; column p is pair ``pairs_[p]``, >0 favours
        the first (lower-index) class of the pair."""
        Xs = (self._check_fitted_X(X) - self.mean_) / self.scale_
        return Xs @ self.coef_.T + self.intercept_

    def dag_path(self, X) -> tuple[np.ndarray, np.ndarray]:
        """DAG list elimination.

        Returns:
            winner (k,) int64 class index into ``classes_``; evaluated (k, M-1) int64 pair indices
            (rows of ``pairs_``) in evaluation order -- exactly M - 1 classifiers per sample.
        """
        X = self._check_fitted_X(X)
        # fold the standardisation into the weights: w.(x - mean)/scale + b = (w/scale).x + b'
        W = self.coef_ / self.scale_
        b = self.intercept_ - W @ self.mean_
        return _dag_linear(np.ascontiguousarray(X), np.ascontiguousarray(W), b,
                           pair_index_matrix(len(self.classes_)))

    def predict(self, X) -> np.ndarray:
        """X (k, d) -> (k,) labels from ``classes_`` by DAG elimination."""
        winner, _ = self.dag_path(X)
        return self.classes_[winner]

    def predict_ovo_votes(self, X) -> np.ndarray:
        """One-vs-one max-wins voting on the same pairwise SVMs (ties -> lowest class index).
        X (k, d) -> (k,) labels. Evaluates all P classifiers."""
        scores = self.decision_function(X)
        M = len(self.classes_)
        votes = np.zeros((scores.shape[0], M), dtype=np.int64)
        win_first = scores > 0
        np.add.at(votes.T, self.pairs_[:, 0], win_first.T)
        np.add.at(votes.T, self.pairs_[:, 1], ~win_first.T)
        return self.classes_[np.argmax(votes, axis=1)]

    def score(self, X, y, sample_weight=None) -> float:
        """Mean accuracy of ``predict`` on (X, y); labels in y must all be known classes."""
        y = np.asarray(y)
        if hasattr(self, 'classes_'):
            unknown = np.setdiff1d(np.unique(y), self.classes_)
            if unknown.size:
                raise ValueError(f'labels unseen in training: {unknown.tolist()} '
                                 f'(model classes: {self.classes_.tolist()})')
        return super().score(X, y, sample_weight=sample_weight)


def default_C_grid(step_log2: int = 2) -> np.ndarray:
    """C = 2^-5, 2^(-5+step), ..., up to 2^15 (the LIBSVM guide's range). (G,) float64."""
    if step_log2 < 1:
        raise ValueError(f'step_log2 must be >= 1, got {step_log2}')
    return 2.0 ** np.arange(-5, 16, step_log2)


def fit_with_validation(X_dev, y_dev, X_val, y_val, C_grid=None, *, standardize=True, tol=1e-3,
                        max_iter=20_000, patience=None):
    """The paper's model selection: train on dev for every C, pick the best validation accuracy,
    retrain that C on dev + val.

    C is visited ascending; ties go to the smallest C (the widest margin). With ``patience`` = k the
    search stops after k consecutive C values whose validation accuracy is below the best so far
    (large C on non-separable data is where SMO is slowest and validation accuracy usually falls);
    ``None`` visits the whole grid. Validation labels must be classes seen in dev.

    Returns:
        (model fitted on dev + val, best_C float, val_scores (G,) float64 accuracy per C in grid
        order, NaN for C values skipped by early stopping)
    """
    C_grid = default_C_grid() if C_grid is None else _check_C_values(C_grid)
    X_dev = _check_X(X_dev, 'X_dev')
    X_val = _check_X(X_val, 'X_val')
    if X_val.shape[0] == 0:
        raise ValueError('empty validation set: X_val has 0 samples')
    if patience is not None and patience < 1:
        raise ValueError(f'patience must be >= 1 or None, got {patience}')
    path = _Path(X_dev, y_dev, standardize=standardize, tol=tol, max_iter=max_iter)
    unknown = np.setdiff1d(np.unique(y_val), path.classes)
    if unknown.size:
        raise ValueError(f'validation labels unseen in development set: {unknown.tolist()}')
    if X_val.shape[1] != X_dev.shape[1]:
        raise ValueError(f'feature count mismatch: X_dev has {X_dev.shape[1]}, X_val {X_val.shape[1]}')
    y_val_idx = np.searchsorted(path.classes, np.asarray(y_val))
    # validation pair scores through the kernel (no weight vectors needed per C):
    # score = sum_t dual_t K(x_t, x_val) + b
    K_val = path.Xs @ ((X_val - path.mean) / path.scale).T
    val_scores = np.full(len(C_grid), np.nan)
    best_acc, worse_run = -1.0, 0
    for C in np.sort(C_grid):
        dual, intercept, _, _ = path.solve(C)
        scores = (dual @ K_val).T + intercept
        acc = float(np.mean(dag_from_scores(scores, len(path.classes)) == y_val_idx))
        val_scores[(C_grid == C) & np.isnan(val_scores)] = acc
        if acc > best_acc:
            best_acc, worse_run = acc, 0
        elif acc < best_acc:
            worse_run += 1
            if patience is not None and worse_run >= patience:
                break
    best_C = float(np.min(C_grid[val_scores == np.nanmax(val_scores)]))
    X_all = np.concatenate([X_dev, X_val])
    y_all = np.concatenate([np.asarray(y_dev), np.asarray(y_val)])
    final = DAGSVM(C=best_C, standardize=standardize, tol=tol, max_iter=max_iter).fit(X_all, y_all)
    return final, best_C, val_scores
