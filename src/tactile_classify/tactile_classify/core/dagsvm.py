"""Soft-margin linear DAGSVM (Platt, Cristianini & Shawe-Taylor 2000), as used by the paper.

One binary soft-margin SVM per unordered pair of classes (i, j), i < j, trained on the samples of
those two classes only, with the classic objective of the paper's eq. (2):

    min_{w, b}  1/2 w^T w + C sum_t max(0, 1 - l_t (w^T x_t + b))
                                                      (hinge loss, bias NOT regularised)

The same C is used for every pair. The pairwise problems are solved by libsvm (scikit-learn's
``SVC(kernel='precomputed')``, whose multi-class mode is exactly this one-vs-one training) on the
linear Gram matrix of the training set, computed once; one Gram serves every C of a grid search
and, sliced, every nested training set (``fit_gram``). The weight vector of each pair is
folded back from its dual coefficients (w_p = sum_t alpha_t l_t x_t), so prediction costs
M - 1 dot products per sample and needs no support vectors.

Prediction is DAG list elimination (``dag_decide``): the candidate list starts as all M classes in
``classes_`` order; the classifier for (first, last) is evaluated and the loser removed, M - 1
times. Only the ends of the list are ever removed, so the candidates are always a contiguous range
[lo, hi] of class indices and the pair to evaluate is ``table[lo, hi]``.

Sign convention (as ``sklearn.svm.SVC(decision_function_shape='ovo')`` for M > 2): pair p = (i, j)
with i < j in the order (0, 1), (0, 2), ..., (0, M-1), (1, 2), ..., (M-2, M-1) over ``classes_``;
a positive pair score favours class i (the lower index), a negative one class j.

Nothing heavy is imported at module level (no numba, no scikit-learn: ``sklearn.base`` alone
pulls in scipy, ~1-2 s): the classifier node imports this module, and its start-up time matters.

Training and offline scoring give the same bits on any CPU, BLAS kernel and thread count: the Gram
is that of the features rounded per row to a fixed-point grid (``exact_gram``: an exact integer
GEMM), every other product (weights, validation and test scores) is an ``ordered_matmul``
(error-free slices, summed in a fixed order) and class sums are numpy's pairwise sums. Only
``predict`` without ``exact`` (the node's per-frame path) is a plain BLAS product.
``DAGSVM`` implements scikit-learn's estimator protocol itself (``get_params`` / ``set_params`` /
``__sklearn_tags__``) and imports libsvm and the validation helpers when it fits or validates;
``sklearn_compat`` gives it the same validation and tags on scikit-learn 1.4 (Ubuntu 24.04's).
"""

from __future__ import annotations

import functools
import numbers
import warnings

import numpy as np

from tactile_common.core.exact import (
    exact_gram,
    ordered_matmul,
    quantise_rows,
    slice_bits,
    split_rows,
)

from . import sklearn_compat

_MODEL_ARRAYS = ('coef_', 'intercept_', 'mean_', 'scale_')


@functools.lru_cache(maxsize=64)
def _pair_tables(n_classes: int) -> tuple[np.ndarray, np.ndarray, tuple]:
    """(pairs (P, 2) int64, table (M, M) int64, table as nested tuples for the scalar path)."""
    if n_classes < 2:
        raise ValueError(f'need at least 2 classes, got {n_classes}')
    i, j = np.triu_indices(n_classes, k=1)
    pairs = np.stack([i, j], axis=1).astype(np.int64)
    table = -np.ones((n_classes, n_classes), dtype=np.int64)
    table[pairs[:, 0], pairs[:, 1]] = np.arange(len(pairs))
    pairs.flags.writeable = False
    table.flags.writeable = False
    return pairs, table, tuple(tuple(int(v) for v in row) for row in table)


def pair_list(n_classes: int) -> np.ndarray:
    """The DAGSVM pair order over class indices.

    Returns:
        (P, 2) int64, P = M(M-1)/2, rows (i, j) with i < j, lexicographic (a fresh array).
    """
    return _pair_tables(int(n_classes))[0].copy()


def pair_index_matrix(n_classes: int) -> np.ndarray:
    """(M, M) int64 table: entry [i, j] (i < j) is the row of (i, j) in ``pair_list``; -1
    elsewhere."""
    return _pair_tables(int(n_classes))[1].copy()


def dag_decide(scores: np.ndarray, n_classes: int, return_path: bool = False):
    """THE DAG decision: list elimination on pair scores.

    Args:
        scores: (k, P) float pair scores, columns in ``pair_list`` order, > 0 favours the lower
            class.
        n_classes: M (P must be M(M-1)/2).
        return_path: also return the pairs evaluated.
    Returns:
        winner (k,) int64 class indices; with ``return_path`` also evaluated (k, M-1) int64 pair
        indices in evaluation order (exactly M - 1 of the P columns are read per sample).
    """
    _, table, rows = _pair_tables(int(n_classes))
    k = scores.shape[0]
    if k == 1:
        # one frame (the ROS node): plain Python on a list is ~10x cheaper than M - 1 rounds of
        # numpy calls on length-1 arrays; same rule, same comparisons
        s = scores[0].tolist()
        lo, hi, path = 0, n_classes - 1, []
        while lo < hi:
            p = rows[lo][hi]
            if return_path:
                path.append(p)
            if s[p] > 0:
                hi -= 1
            else:
                lo += 1
        winner = np.array([lo], dtype=np.int64)
        return (winner, np.array([path], dtype=np.int64)) if return_path else winner
    idx = np.arange(k)
    lo = np.zeros(k, dtype=np.int64)
    hi = np.full(k, n_classes - 1, dtype=np.int64)
    path = np.empty((k, max(n_classes - 1, 0)), dtype=np.int64)
    for step in range(n_classes - 1):
        p = table[lo, hi]
        path[:, step] = p
        first_wins = scores[idx, p] > 0
        hi -= first_wins
        lo += ~first_wins
    return (lo, path) if return_path else lo


def _check_C(C) -> float:
    if isinstance(C, bool) or not isinstance(C, numbers.Real) or not np.isfinite(C) or C <= 0:
        raise ValueError(f'C must be a positive finite number, got {C!r}')
    return float(C)


def _check_C_values(C_values) -> np.ndarray:
    C_values = np.asarray(C_values, dtype=np.float64).reshape(-1)
    if C_values.size == 0 or not np.all(np.isfinite(C_values)) or np.any(C_values <= 0):
        raise ValueError(f'C values must be positive and finite, got {C_values.tolist()}')
    return C_values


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


def standardisation(X: np.ndarray, standardize: bool) -> tuple[np.ndarray, np.ndarray]:
    """Per-feature (mean, scale), each (d,) float64: the training mean and std, or (0, 1) when
    ``standardize`` is false (the paper's protocol). A feature constant on the training set keeps
    scale 1 (it carries no information)."""
    d = X.shape[1]
    if not standardize:
        return np.zeros(d), np.ones(d)
    mean = X.mean(axis=0)
    std = X.std(axis=0)
    scale = np.where(std > 1e-12 * max(1.0, float(np.max(np.abs(mean)))), std, 1.0)
    return mean, scale


def fit_gram(K: np.ndarray, y_idx: np.ndarray, n_classes: int, C: float, *, tol: float = 1e-3,
             max_iter: int = -1, cache_size: float = 200.0):
    """All pairwise soft-margin SVMs at one C on a precomputed linear Gram matrix (libsvm).

    Args:
        K: (n, n) float64 Gram matrix x_s . x_t of the (scaled) training samples.
        y_idx: (n,) int64 class indices; every class 0..M-1 must occur.
        n_classes: M.
        C: penalty, > 0. tol: libsvm's KKT tolerance. max_iter: libsvm iteration cap per pair
            (-1: none).
    Returns:
        dual (P, n) float64 signed dual coefficients alpha_t * l_t of pair p (zero outside the pair;
        l_t = +1 for the pair's lower class), intercept (P,) float64 (pair score =
        dual[p] @ K[:, x] + intercept[p]), n_iter (P,) int64 libsvm iterations.
    """
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.svm import SVC

    n = K.shape[0]
    svc = SVC(C=float(C), kernel='precomputed', tol=float(tol), max_iter=int(max_iter),
              cache_size=cache_size, decision_function_shape='ovo')
    with warnings.catch_warnings():
        # a capped pair is reported through n_iter (``converged_``), not a warning per fit
        warnings.simplefilter('ignore', ConvergenceWarning)
        svc.fit(K, y_idx)
    P = n_classes * (n_classes - 1) // 2
    dual = np.zeros((P, n))
    sv = svc.support_
    if n_classes == 2:
        # binary SVC reports the score of classes_[1]; ours favours the lower class
        dual[0, sv] = -svc.dual_coef_[0]
        intercept = -svc.intercept_.astype(np.float64)
    else:
        # libsvm's one-vs-one layout: the coefficients of pair (i, j) are row j-1 for the support
        # vectors of class i and row i for those of class j (sklearn's ``_one_vs_one_coef``)
        start = np.concatenate([[0], np.cumsum(svc.n_support_)])
        sv_class = [sv[start[c]:start[c + 1]] for c in range(n_classes)]
        coef_class = [slice(start[c], start[c + 1]) for c in range(n_classes)]
        pairs, _, _ = _pair_tables(n_classes)
        for p, (i, j) in enumerate(pairs.tolist()):
            dual[p, sv_class[i]] = svc.dual_coef_[j - 1, coef_class[i]]
            dual[p, sv_class[j]] = svc.dual_coef_[i, coef_class[j]]
        intercept = svc.intercept_.astype(np.float64)
    return dual, intercept, np.asarray(svc.n_iter_, dtype=np.int64).reshape(-1)


def search_C(C_grid, evaluate, patience: int | None = None, same_below: float | None = None,
             max_score: float | None = None) -> tuple[float, np.ndarray]:
    """Grid search over C, ascending, on a validation score.

    ``evaluate(C) -> float`` (higher is better) is called for C in ascending order. With
    ``patience`` = k the search stops after k consecutive C values scoring below the best so far;
    a score equal to the best breaks the run (resets the count), a better one becomes the best.
    Ties go to the smallest C (the widest margin). C values <= ``same_below`` are known to score
    the same (see ``saturation_C``): only the largest of them is evaluated. Once a score reaches
    ``max_score`` (e.g. accuracy 1.0) the search stops: a larger C could at best tie, and ties go
    to the smaller C.

    Returns:
        (best C, scores (G,) float64 in the order of ``C_grid``, NaN where early stopping skipped).
    """
    C_grid = _check_C_values(C_grid)
    if patience is not None and (isinstance(patience, bool) or patience < 1):
        raise ValueError(f'patience must be >= 1 or None, got {patience}')
    seen: dict[float, float] = {}
    best, worse_run = -np.inf, 0
    values = np.unique(C_grid)           # ascending, each value once
    plateau = values[values <= same_below] if same_below is not None else values[:0]
    if plateau.size > 1:
        values = values[plateau.size - 1:]
    for C in values:
        acc = float(evaluate(float(C)))
        seen[float(C)] = acc
        if acc > best:
            best, worse_run = acc, 0
            if max_score is not None and best >= max_score:
                break
        elif acc == best:
            worse_run = 0
        else:
            worse_run += 1
            if patience is not None and worse_run >= patience:
                break
    for C in plateau[:-1]:
        seen[float(C)] = seen[float(plateau[-1])]
    scores = np.array([seen.get(float(C), np.nan) for C in C_grid])
    best_C = float(np.min(C_grid[scores == np.nanmax(scores)]))
    return best_C, scores


def saturation_C(K: np.ndarray, y_idx: np.ndarray, n_classes: int) -> float:
    """The C below which every pairwise SVM has all its dual variables at the bound C.

    With alpha_t = C for all t of pair p, f_p(x) = C g_p(x), g_p(x) = sum_t l_t K(x_t, x), and that
    is the optimum iff some bias keeps every sample on or inside its margin:
    C (max_{l=+1} g_p - min_{l=-1} g_p) <= 2 (and the pair is balanced, so sum_t alpha_t l_t = 0).
    libsvm's bias is then proportional to C too, so the DAG decision is the same for every C below
    ``min_p`` of that bound: a grid search need fit only one such C.

    Args:
        K: (n, n) training Gram matrix; y_idx (n,) class indices 0..M-1.
    Returns:
        the bound (float; 0.0 if some pair is unbalanced, where the argument does not apply).
    """
    counts = np.bincount(y_idx, minlength=n_classes)
    # (n, M): sum of K over each class; numpy's pairwise sum along a row has one order on any CPU
    Kc = np.stack([K[:, y_idx == c].sum(axis=1) for c in range(n_classes)], axis=1)
    bound = np.inf
    for i, j in _pair_tables(n_classes)[0].tolist():
        if counts[i] != counts[j]:
            return 0.0
        g = Kc[:, i] - Kc[:, j]
        spread = g[y_idx == i].max() - g[y_idx == j].min()
        if spread > 0:
            bound = min(bound, 2.0 / spread)
    return float(bound)


class _EstimatorProtocol:
    """scikit-learn's estimator protocol without importing scikit-learn (what ``BaseEstimator`` +
    ``ClassifierMixin`` provide and ``check_estimator`` exercises). Parameters are the names of
    ``__init__``'s arguments, stored unchanged as attributes."""

    _estimator_type = 'classifier'
    _param_names: tuple = ()

    def get_params(self, deep=True) -> dict:
        return {name: getattr(self, name) for name in self._param_names}

    def set_params(self, **params):
        for name, value in params.items():
            if name not in self._param_names:
                raise ValueError(f'invalid parameter {name!r} for {type(self).__name__}; valid '
                                 f'parameters: {list(self._param_names)}')
            setattr(self, name, value)
        return self

    def __repr__(self) -> str:
        args = ', '.join(f'{k}={v!r}' for k, v in self.get_params().items())
        return f'{type(self).__name__}({args})'

    def __sklearn_tags__(self):
        return sklearn_compat.classifier_tags()

    def _more_tags(self) -> dict:
        # scikit-learn < 1.6 reads these instead (it must be in the class of __sklearn_tags__)
        return sklearn_compat.classifier_more_tags()

    def score(self, X, y, sample_weight=None) -> float:
        """Mean accuracy of ``predict`` on (X, y) (weighted by ``sample_weight`` if given)."""
        y = np.asarray(y)
        correct = self.predict(X, exact=True) == y.reshape(-1) \
            if y.ndim == 2 and y.shape[1] == 1 else self.predict(X, exact=True) == y
        return float(np.average(correct, weights=sample_weight))


class DAGSVM(_EstimatorProtocol):
    """Linear soft-margin DAGSVM (scikit-learn estimator API).

    Parameters:
        C: float > 0, soft-margin penalty, shared by every pair.
        standardize: fit a per-feature mean/std on the training data and apply it before the SVMs.
            Default False: the paper trains on the signals as measured (newtons); True is the
            ablation.
        tol: libsvm's stopping tolerance on the maximal KKT violation.
        max_iter: libsvm iteration cap per pair (-1: none); ``converged_`` records whether it bound.

    Fitted attributes:
        classes_ (M,) sorted labels; pairs_ (P, 2) int64 class indices; coef_ (P, d) float64 and
        intercept_ (P,) float64 act on scaled features (x - mean_) / scale_; mean_, scale_ (d,)
        float64; n_iter_ (P,) int64; converged_ (P,) bool; n_features_in_.

    ``predict`` is the one evaluator (DAG elimination on folded weights cached at fit / load time).
    ``decision_function`` returns what ``SVC(decision_function_shape='ovo')`` returns: (k, P) pair
    scores for M > 2, (k,) favouring ``classes_[1]`` for M = 2.
    """

    decision_function_shape = 'ovo'
    _param_names = ('C', 'standardize', 'tol', 'max_iter')

    def __init__(self, C=1.0, standardize=False, tol=1e-3, max_iter=-1):
        self.C = C
        self.standardize = standardize
        self.tol = tol
        self.max_iter = max_iter

    # ------------------------------------------------------------------ fitting
    def fit(self, X, y):
        """Train all M(M-1)/2 pairwise SVMs. X (k, d) float, y (k,) labels (at least 2 classes)."""
        from sklearn.utils.multiclass import check_classification_targets

        C = _check_C(self.C)
        X, y = sklearn_compat.validate_data(self, X, y, dtype=np.float64)
        check_classification_targets(y)
        classes, y_idx = np.unique(y, return_inverse=True)
        if len(classes) < 2:
            raise ValueError(f'training set has only one class ({classes.tolist()}); need at '
                             'least 2')
        mean, scale = standardisation(X, bool(self.standardize))
        Xs = quantise_rows((X - mean) / scale if self.standardize else X)
        dual, intercept, n_iter = fit_gram(exact_gram(Xs), y_idx.astype(np.int64), len(classes),
                                           C, tol=self.tol, max_iter=self.max_iter)
        # (two slices: ~1e-12 relative, far below what the solver's tolerance leaves in w)
        self._set_model(classes, ordered_matmul(dual, Xs, n_slices=2), intercept, mean, scale,
                        n_iter)
        return self

    def _set_model(self, classes, coef, intercept, mean, scale, n_iter=None):
        self.classes_ = np.asarray(classes)
        self.pairs_ = pair_list(len(self.classes_))
        self.coef_ = np.ascontiguousarray(coef, dtype=np.float64)
        self.intercept_ = np.asarray(intercept, dtype=np.float64)
        self.mean_ = np.asarray(mean, dtype=np.float64)
        self.scale_ = np.asarray(scale, dtype=np.float64)
        self.n_features_in_ = self.coef_.shape[1]
        if n_iter is not None:
            self.n_iter_ = np.asarray(n_iter, dtype=np.int64)
            self.converged_ = (self.n_iter_ < self.max_iter) if self.max_iter > 0 else \
                np.ones(len(self.n_iter_), dtype=bool)
        self._build_evaluator()
        return self

    @classmethod
    def from_arrays(cls, classes, coef, intercept, mean=None, scale=None, **params) -> 'DAGSVM':
        """A fitted model from its arrays (``load_model``, hand-made models in tests).

        classes (M,), coef (P, d), intercept (P,), mean / scale (d,) (default 0 / 1).
        """
        coef = np.asarray(coef, dtype=np.float64)
        d = coef.shape[1]
        model = cls(**params)
        return model._set_model(classes, coef, intercept,
                                np.zeros(d) if mean is None else mean,
                                np.ones(d) if scale is None else scale)

    def _build_evaluator(self):
        """Fold the scaling into the weights once: w.(x - mean)/scale + b = W.x + b'."""
        M = len(self.classes_)
        P = M * (M - 1) // 2
        if self.coef_.shape[0] != P or self.intercept_.shape != (P,):
            raise ValueError(f'{M} classes need {P} pair classifiers, got coef {self.coef_.shape}, '
                             f'intercept {self.intercept_.shape}')
        W = self.coef_ / self.scale_
        self._W = np.ascontiguousarray(W)
        self._WT = np.ascontiguousarray(W.T)       # (d, P): X @ _WT is one contiguous GEMV
        self._W_slices = None                      # split on the first exact score, not at load
        self._b = self.intercept_ - ordered_matmul(W, self.mean_[:, None])[:, 0]
        self._M = M
        # plain float arrays of the right width skip sklearn's validation (a model fitted on a
        # DataFrame keeps it, for the feature-name checks)
        self._fast = getattr(self, 'feature_names_in_', None) is None

    # ------------------------------------------------------------------ prediction
    def _pair_scores(self, X, exact: bool = False) -> np.ndarray:
        """(k, d) -> (k, P) pair scores in ``pairs_`` order; > 0 favours the lower class.

        ``exact``: the same bits on any CPU and BLAS: X rounded per row to the fixed-point grid
        training uses (``quantise_rows``) times W in two error-free slices, two exact BLAS
        products; else one BLAS product (the node's per-frame path), whose last bits may differ."""
        if (not exact and getattr(self, '_fast', False) and type(X) is np.ndarray and X.ndim == 2
                and X.shape[1] == self.n_features_in_ and X.dtype.kind == 'f' and X.shape[0]):
            # fast path for plain float arrays (the node's single frame): the checks that matter
            if not np.isfinite(X).all():
                raise ValueError('Input X contains NaN or infinity.')
            s = X @ self._WT
            s += self._b
            return s
        from sklearn.utils.validation import check_is_fitted

        check_is_fitted(self, '_W')
        X = sklearn_compat.validate_data(self, X, reset=False, dtype=np.float64)
        if exact:
            if self._W_slices is None:
                # W in two error-free slices (enough for a decision's sign)
                self._W_slices = split_rows(self._W, slice_bits(self._W.shape[1]), 2)
            rows = split_rows(X, slice_bits(X.shape[1]), n_slices=1)   # = quantise_rows(X)
            return ordered_matmul(rows, self._W_slices, n_slices=2) + self._b
        return X @ self._W.T + self._b

    def predict(self, X, exact: bool = False) -> np.ndarray:
        """X (k, d) -> (k,) labels from ``classes_`` by DAG elimination (M - 1 pairs per sample).

        ``exact``: scores computed the same on any CPU (offline evaluation: ``score``, reproduce);
        the default is one BLAS product, for the node's frames."""
        winner = dag_decide(self._pair_scores(X, exact), self._M)
        return self.classes_[winner]

    def dag_path(self, X) -> tuple[np.ndarray, np.ndarray]:
        """winner (k,) int64 class index into ``classes_``; evaluated (k, M-1) int64 rows of
        ``pairs_`` in evaluation order -- exactly M - 1 classifiers per sample."""
        return dag_decide(self._pair_scores(X), self._M, return_path=True)

    def decision_function(self, X) -> np.ndarray:
        """Pair scores, as ``SVC(decision_function_shape='ovo')``: (k, P) with column p for pair
        ``pairs_[p]`` (> 0 favours the lower class) when M > 2; (k,) (> 0 favours ``classes_[1]``)
        when M = 2."""
        s = self._pair_scores(X)
        return -s[:, 0] if self._M == 2 else s

    def predict_ovo_votes(self, X, exact: bool = False) -> np.ndarray:
        """One-vs-one max-wins voting on the same pairwise SVMs (ties -> lowest class index).
        X (k, d) -> (k,) labels. Evaluates all P classifiers (``exact`` as in ``predict``)."""
        scores = self._pair_scores(X, exact)      # checks fitted-ness first
        votes = np.zeros((scores.shape[0], self._M), dtype=np.int64)
        win_first = scores > 0
        np.add.at(votes.T, self.pairs_[:, 0], win_first.T)
        np.add.at(votes.T, self.pairs_[:, 1], ~win_first.T)
        return self.classes_[np.argmax(votes, axis=1)]

    def score(self, X, y, sample_weight=None) -> float:
        """Mean accuracy of ``predict`` on (X, y); labels in y must all be known classes."""
        y = np.asarray(y)
        if hasattr(self, 'classes_') and y.ndim == 1:
            unknown = np.setdiff1d(np.unique(y), self.classes_)
            if unknown.size:
                raise ValueError(f'labels unseen in training: {unknown.tolist()} '
                                 f'(model classes: {self.classes_.tolist()})')
        return super().score(X, y, sample_weight=sample_weight)



# The C grid is relative to the training set: C = 2^k / mean_t ||x_t||^2. Scaling every feature by
# one common factor s is the same SVM with C * s^2, so this is the LIBSVM guide's grid for data of
# unit mean squared norm, whatever the units (forces in newtons: ||x||^2 spans 1e-5 .. 3e-2 over
# the signal sizes here). k = -15 is below every pair's saturation point (``saturation_C``).
C_LOG2_RANGE = (-15, 15)


def default_C_grid(step_log2: int = 2, log2_range=C_LOG2_RANGE) -> np.ndarray:
    """Relative C multipliers 2^lo, 2^(lo+step), ..., up to 2^hi. (G,) float64."""
    if isinstance(step_log2, bool) or not isinstance(step_log2, numbers.Integral) or step_log2 < 1:
        raise ValueError(f'step_log2 must be an integer >= 1, got {step_log2!r}')
    lo, hi = log2_range
    return 2.0 ** np.arange(lo, hi + 1, step_log2)


def fit_with_validation(X_dev, y_dev, X_val, y_val, C_grid=None, *, standardize=False, tol=1e-3,
                        max_iter=-1, patience=None, gram=None, timings=None, relative_C=True,
                        info=None):
    """The paper's model selection: train on dev for every C, pick the best validation accuracy,
    retrain that C on dev + val.

    Args:
        X_dev (a, d), y_dev (a,), X_val (b, d), y_val (b,): features and labels; validation labels
            must be classes seen in dev.
        C_grid: C values (default ``default_C_grid()``), searched by ``search_C`` with ``patience``;
            with ``relative_C`` (default) they are multiples of 1 / mean ||x||^2 over the (scaled)
            development set, else absolute C.
        gram: optional precomputed (a + b, a + b) Gram matrix ``exact_gram([X_dev; X_val])``
            (only without standardisation; ``reproduce`` slices one Gram of the whole dataset).
        timings: optional dict; 'gram', 'search', 'final' seconds are added to it.
        info: optional dict, filled with 'C_unit' (absolute C of relative 1), 'C_values' (absolute
            grid), 'saturation_C', 'best_on_edge' ('low' / 'high' / None) and 'saturated' (the
            chosen C is below the saturation point: all dual variables at the bound).
    Returns:
        (model fitted on dev + val, best_C float (absolute), val_scores (G,) float64 accuracy per
        C in grid order, NaN for C values skipped by early stopping)
    """
    import time

    C_grid = default_C_grid() if C_grid is None else _check_C_values(C_grid)
    X_dev, X_val = _check_X(X_dev, 'X_dev'), _check_X(X_val, 'X_val')
    y_dev, y_val = np.asarray(y_dev), np.asarray(y_val)
    if X_dev.shape[0] == 0 or X_val.shape[0] == 0:
        raise ValueError(f'empty {"development" if X_dev.shape[0] == 0 else "validation"} set: '
                         f'{"X_dev" if X_dev.shape[0] == 0 else "X_val"} has 0 samples')
    if X_val.shape[1] != X_dev.shape[1]:
        raise ValueError(f'feature count mismatch: X_dev has {X_dev.shape[1]}, X_val '
                         f'{X_val.shape[1]}')
    classes, y_dev_idx = np.unique(y_dev, return_inverse=True)
    if len(classes) < 2:
        raise ValueError(f'development set has only one class ({classes.tolist()})')
    unknown = np.setdiff1d(np.unique(y_val), classes)
    if unknown.size:
        raise ValueError(f'validation labels unseen in development set: {unknown.tolist()}')
    if gram is not None and standardize:
        raise ValueError('a precomputed Gram matrix cannot be combined with standardize=True '
                         '(the scaling depends on the training set)')
    t = {'gram': 0.0, 'search': 0.0, 'final': 0.0}
    a, M = X_dev.shape[0], len(classes)
    t0 = time.perf_counter()
    mean, scale = standardisation(X_dev, standardize)
    if gram is None:
        Xd = (X_dev - mean) / scale
        K_dev = exact_gram(Xd)
        K_val = exact_gram((X_val - mean) / scale, Xd)
    else:
        K_dev, K_val = gram[:a, :a], gram[a:, :a]
    t['gram'] += time.perf_counter() - t0
    y_val_idx = np.searchsorted(classes, y_val)
    unit = 1.0 / float(np.mean(np.diag(K_dev))) if relative_C else 1.0
    if not np.isfinite(unit) or unit <= 0:
        raise ValueError('the development features are all zero: no C scale')
    C_abs = C_grid * unit
    K_dev = np.ascontiguousarray(K_dev)
    sat = saturation_C(K_dev, y_dev_idx, M)
    d = X_dev.shape[1]
    if d < a:
        # few features: validation scores through the weights w = dual Q_dev (P x d), far fewer
        # products than through the (b x a) kernel; Q = the rows the Gram was computed from
        # (two slices: these scores only feed the DAG's decisions)
        Q_dev_T = split_rows(quantise_rows((X_dev - mean) / scale).T, slice_bits(a), 2)
        Q_val = split_rows((X_val - mean) / scale, slice_bits(d), n_slices=1)   # quantised rows

        def val_scores_of(dual):
            return ordered_matmul(Q_val, ordered_matmul(dual, Q_dev_T, n_slices=2).T, n_slices=2)
    else:
        K_val_slices = split_rows(K_val, slice_bits(a), 2)      # split once, used for every C

        def val_scores_of(dual):
            return ordered_matmul(K_val_slices, dual.T, n_slices=2)

    def evaluate(C):
        dual, intercept, _ = fit_gram(K_dev, y_dev_idx, M, C, tol=tol, max_iter=max_iter)
        return float(np.mean(dag_decide(val_scores_of(dual) + intercept, M) == y_val_idx))

    t0 = time.perf_counter()
    best_C, val_scores = search_C(C_abs, evaluate, patience, same_below=0.5 * sat, max_score=1.0)
    t['search'] += time.perf_counter() - t0
    if info is not None:
        info.update(C_unit=unit, C_values=C_abs.tolist(), saturation_C=sat,
                    saturated=best_C <= 0.5 * sat, best_on_edge='low' if best_C == C_abs.min() else
                    'high' if best_C == C_abs.max() else None)
    t0 = time.perf_counter()
    X_all = np.concatenate([X_dev, X_val])
    y_all = np.concatenate([y_dev, y_val])
    if gram is None:
        final = DAGSVM(C=best_C, standardize=standardize, tol=tol, max_iter=max_iter).fit(X_all,
                                                                                          y_all)
    else:
        final = DAGSVM(C=best_C, standardize=False, tol=tol, max_iter=max_iter)
        final_classes, y_all_idx = np.unique(y_all, return_inverse=True)
        dual, intercept, n_iter = fit_gram(np.ascontiguousarray(gram), y_all_idx, M, best_C,
                                           tol=tol, max_iter=max_iter)
        final.n_features_in_ = X_all.shape[1]
        final._set_model(final_classes, ordered_matmul(dual, quantise_rows(X_all), n_slices=2),
                         intercept,
                         np.zeros(X_all.shape[1]),
                         np.ones(X_all.shape[1]), n_iter)
    t['final'] += time.perf_counter() - t0
    if timings is not None:
        for key, v in t.items():
            timings[key] = timings.get(key, 0.0) + v
    return final, best_C, val_scores
