"""Models of partial presses: one DAGSVM with calibrated probabilities per bin of press depth.

A frame 2 mm into a press looks nothing like the paper's 10 mm press: a model trained at 10 mm
is at chance there, and one linear model over all depths loses accuracy at every depth. So the
press is cut into depth bins ``(edges[b], edges[b + 1]]`` (metres) and each bin gets its own
DAGSVM, model-selected as the paper does (C on the validation set, refit on development +
validation: ``dagsvm.fit_with_validation``), plus a :class:`~tactile_classify.core.calibration.
PairwiseCouplingCalibrator` fitted on the validation scores of the development-only model at
the chosen C (libsvm's recipe: sigmoids from held-out scores, applied to the final model).

The depth of a frame is what the caller knows about the press: the arm's travel past the
object's top, or its travel since a contact detector's alarm. A bin whose training frames lack
a class (e.g. a class that is never still in contact that deep after the alarm) gives that
class probability ``absent_proba``.
"""

from __future__ import annotations

import numbers

import numpy as np

from tactile_classify.core.calibration import PairwiseCouplingCalibrator, pair_scores
from tactile_classify.core.dagsvm import (
    DAGSVM,
    _check_X,
    _EstimatorProtocol,
    dag_decide,
    default_C_grid,
    fit_with_validation,
)

__all__ = ['DepthBinnedClassifier']


class DepthBinnedClassifier(_EstimatorProtocol):
    """One calibrated DAGSVM per depth bin (scikit-learn style, with depth as an extra input).

    Parameters (keyword only):
        edges: increasing bin edges, metres; bin b holds depths in ``(edges[b], edges[b + 1]]``.
        C_step_log2, patience: the C grid search of ``fit_with_validation``.
        sharpen: fit the calibrators' sharpness (``PairwiseCouplingCalibrator``).
        absent_proba: probability given to a class the bin's training frames do not contain.

    Fitted attributes:
        classes_ (M,) all classes; models_ list of DAGSVM per bin (development + validation);
        dev_models_ the development-only DAGSVMs at the same C (their validation scores fitted
        the calibrators: held-out data for tuning what comes after, e.g. a decision rule);
        calibrators_ list of PairwiseCouplingCalibrator per bin; bin_classes_ list of (M_b,)
        arrays; best_C_ (B,) float64; n_train_ (B,) int64 development + validation frames per bin.
    """

    _param_names = ('edges', 'C_step_log2', 'patience', 'sharpen', 'absent_proba')

    def __init__(self, *, edges=(0.0, 0.01), C_step_log2=2, patience=2, sharpen=True,
                 absent_proba=1e-4):
        self.edges = edges
        self.C_step_log2 = C_step_log2
        self.patience = patience
        self.sharpen = sharpen
        self.absent_proba = absent_proba

    def _edges(self) -> np.ndarray:
        e = np.asarray(self.edges, dtype=np.float64)
        if e.ndim != 1 or e.size < 2 or not np.isfinite(e).all() or np.any(np.diff(e) <= 0):
            raise ValueError(f'edges must be >= 2 increasing finite depths, got {self.edges!r}')
        return e

    def bin_edges(self) -> np.ndarray:
        """(B + 1,) the checked bin edges, metres."""
        return self._edges()

    def bin_of(self, depth) -> np.ndarray:
        """(k,) depths (m) -> (k,) int64 bin index; ValueError if a depth is outside the bins."""
        e = self._edges()
        d = np.asarray(depth, dtype=np.float64).reshape(-1)
        b = np.searchsorted(e, d, side='left') - 1
        bad = (b < 0) | (b >= e.size - 1) | ~np.isfinite(d)
        if bad.any():
            raise ValueError(f'{int(bad.sum())} depth(s) outside the bins ({e[0]!r}, {e[-1]!r}] m, '
                             f'e.g. {d[bad][0]!r}')
        return b

    def fit(self, X, y, depth, X_val, y_val, depth_val, *, progress=None):
        """Fit every bin.

        Args:
            X (n, d), y (n,), depth (n,): development frames, labels and depths (m).
            X_val, y_val, depth_val: the validation frames (C selection and calibration).
            progress: optional callable(bin index) after each bin (e.g. a tqdm update).
        """
        X, Xv = _check_X(X, 'X'), _check_X(X_val, 'X_val')
        y, yv = np.asarray(y).reshape(-1), np.asarray(y_val).reshape(-1)
        bd, bv = self.bin_of(depth), self.bin_of(depth_val)
        if len(y) != len(X) or len(yv) != len(Xv) or len(bd) != len(X) or len(bv) != len(Xv):
            raise ValueError('X, y, depth (and their validation counterparts) must have equal '
                             'length')
        ap = self.absent_proba
        if isinstance(ap, bool) or not isinstance(ap, numbers.Real) or not 0 < ap < 1:
            raise ValueError(f'absent_proba must lie in (0, 1), got {ap!r}')
        self.classes_ = np.unique(np.concatenate([y, yv]))
        grid = default_C_grid(self.C_step_log2)
        n_bins = self._edges().size - 1
        self.models_, self.dev_models_, self.calibrators_, self.bin_classes_ = [], [], [], []
        self.best_C_ = np.zeros(n_bins)
        self.n_train_ = np.zeros(n_bins, dtype=np.int64)
        for b in range(n_bins):
            d_rows, v_rows = bd == b, bv == b
            yd = y[d_rows]
            keep = v_rows & np.isin(yv, yd)
            if len(np.unique(yd)) < 2 or not keep.any():
                lo, hi = self._edges()[b], self._edges()[b + 1]
                raise ValueError(f'depth bin {b} ({lo!r}, {hi!r}] m '
                                 f'has {len(np.unique(yd))} development class(es) and '
                                 f'{int(keep.sum())} usable validation frames; need >= 2 and >= 1')
            Xd, Xvb, yvb = X[d_rows], Xv[keep], yv[keep]
            final, C, _ = fit_with_validation(Xd, yd, Xvb, yvb, grid, patience=self.patience)
            dev_model = DAGSVM(C=C).fit(Xd, yd)
            cal = PairwiseCouplingCalibrator(classes=final.classes_, sharpen=self.sharpen)
            cal.fit(pair_scores(dev_model, Xvb), yvb)
            self.models_.append(final)
            self.dev_models_.append(dev_model)
            self.calibrators_.append(cal)
            self.bin_classes_.append(final.classes_)
            self.best_C_[b] = C
            self.n_train_[b] = int(d_rows.sum() + keep.sum())
            if progress is not None:
                progress(b)
        self.n_features_in_ = X.shape[1]
        return self

    def _check_fitted(self):
        if not hasattr(self, 'models_'):
            raise ValueError('this DepthBinnedClassifier is not fitted yet; call fit first')

    def _models(self, use: str) -> list:
        if use == 'final':
            return self.models_
        if use == 'dev' and getattr(self, 'dev_models_', None):
            return self.dev_models_
        raise ValueError(f"use must be 'final' or 'dev' (dev models exist only after fit), "
                         f"got {use!r}")

    def predict_proba(self, X, depth, *, use: str = 'final') -> np.ndarray:
        """(k, d) frames at (k,) depths -> (k, M) probabilities over ``classes_``; ``use='dev'``
        scores with the development-only models."""
        self._check_fitted()
        models = self._models(use)
        X = _check_X(X)
        b = self.bin_of(depth)
        if len(b) != len(X):
            raise ValueError(f'{len(X)} frames but {len(b)} depths')
        out = np.empty((len(X), len(self.classes_)))
        for k in np.unique(b).tolist():
            rows = b == k
            p = self.calibrators_[k].predict_proba(pair_scores(models[k], X[rows]))
            out[rows] = self._expand(k, p)
        return out

    def predict_with_proba(self, X, depth, *, use: str = 'final') -> tuple[np.ndarray, np.ndarray]:
        """Both at the cost of one pass of pair scores: ((k,) DAG labels, (k, M) probabilities)."""
        self._check_fitted()
        models = self._models(use)
        X = _check_X(X)
        b = self.bin_of(depth)
        if len(b) != len(X):
            raise ValueError(f'{len(X)} frames but {len(b)} depths')
        labels = np.empty(len(X), dtype=self.classes_.dtype)
        out = np.empty((len(X), len(self.classes_)))
        for k in np.unique(b).tolist():
            rows = b == k
            S = pair_scores(models[k], X[rows])
            labels[rows] = self.bin_classes_[k][dag_decide(S, len(self.bin_classes_[k]))]
            out[rows] = self._expand(k, self.calibrators_[k].predict_proba(S))
        return labels, out

    def _expand(self, k: int, p: np.ndarray) -> np.ndarray:
        """Bin k's probabilities over its classes -> over ``classes_`` (absent: absent_proba)."""
        cols = np.searchsorted(self.classes_, self.bin_classes_[k])
        if len(cols) == len(self.classes_):
            return p
        full = np.full((p.shape[0], len(self.classes_)), float(self.absent_proba))
        full[:, cols] = p * (1.0 - self.absent_proba * (len(self.classes_) - len(cols)))
        return full

    def predict(self, X, depth, *, use: str = 'final') -> np.ndarray:
        """(k, d) frames at (k,) depths -> (k,) labels: each bin's DAG decision."""
        self._check_fitted()
        models = self._models(use)
        X = _check_X(X)
        b = self.bin_of(depth)
        out = np.empty(len(X), dtype=self.classes_.dtype)
        for k in np.unique(b).tolist():
            rows = b == k
            out[rows] = models[k].predict(X[rows])
        return out

    def to_arrays(self) -> dict:
        """Plain arrays (npz-ready) of every bin's final model: weights, scaling, calibration."""
        self._check_fitted()
        out = {'edges': self._edges(), 'classes': self.classes_, 'best_C': self.best_C_,
               'absent_proba': np.float64(self.absent_proba)}
        for b, (m, c) in enumerate(zip(self.models_, self.calibrators_, strict=True)):
            out.update({f'bin{b}_classes': m.classes_, f'bin{b}_coef': m.coef_,
                        f'bin{b}_intercept': m.intercept_, f'bin{b}_mean': m.mean_,
                        f'bin{b}_scale': m.scale_})
            out.update({f'bin{b}_{k}': v for k, v in c.to_arrays().items() if k != 'classes'})
        return out

    @classmethod
    def from_arrays(cls, arrays: dict) -> 'DepthBinnedClassifier':
        """The inverse of :meth:`to_arrays`."""
        edges = np.asarray(arrays['edges'], dtype=np.float64)
        model = cls(edges=edges, absent_proba=float(arrays['absent_proba']))
        model._edges()
        model.classes_ = np.asarray(arrays['classes'])
        model.best_C_ = np.asarray(arrays['best_C'], dtype=np.float64)
        model.models_, model.calibrators_, model.bin_classes_ = [], [], []
        for b in range(edges.size - 1):
            classes = np.asarray(arrays[f'bin{b}_classes'])
            m = DAGSVM.from_arrays(classes, arrays[f'bin{b}_coef'], arrays[f'bin{b}_intercept'],
                                   arrays[f'bin{b}_mean'], arrays[f'bin{b}_scale'])
            c = PairwiseCouplingCalibrator.from_arrays(classes, arrays[f'bin{b}_A'],
                                                       arrays[f'bin{b}_B'], arrays[f'bin{b}_n_fit'],
                                                       float(arrays[f'bin{b}_min_prob']),
                                                       float(arrays[f'bin{b}_beta']))
            model.models_.append(m)
            model.calibrators_.append(c)
            model.bin_classes_.append(classes)
        model.n_train_ = np.zeros(edges.size - 1, dtype=np.int64)
        model.n_features_in_ = model.models_[0].n_features_in_
        return model

    @classmethod
    def from_bins(cls, edges, classes, models, calibrators, *,
                  absent_proba=1e-4) -> 'DepthBinnedClassifier':
        """A fitted classifier from its parts (the model file): per bin a fitted DAGSVM and its
        calibrator over that DAGSVM's classes, a subset of ``classes``."""
        model = cls(edges=np.asarray(edges, dtype=np.float64), absent_proba=float(absent_proba))
        n_bins = model._edges().size - 1
        if len(models) != n_bins or len(calibrators) != n_bins:
            raise ValueError(f'{n_bins} bins need as many models and calibrators, got '
                             f'{len(models)} and {len(calibrators)}')
        model.classes_ = np.asarray(classes)
        model.models_, model.calibrators_ = list(models), list(calibrators)
        model.bin_classes_ = [np.asarray(m.classes_) for m in models]
        model.best_C_ = np.array([float(m.C) for m in models])
        model.n_train_ = np.zeros(n_bins, dtype=np.int64)
        model.n_features_in_ = models[0].n_features_in_
        return model
