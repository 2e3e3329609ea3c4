"""Comparison classifiers, selected on the same validation split as DAGSVM and retrained on
dev + val (ties -> smallest C).

- ``ovr``: one-vs-rest linear SVMs, scikit-learn ``LinearSVC`` (liblinear, primal Newton solver:
  squared hinge, deterministic) on standardised features, predict = argmax score. liblinear
  regularises the bias; intercept_scaling = 10 makes that penalty 100x weaker but not zero. So this
  changes the loss as well as the multi-class scheme. (An exact hinge-loss SMO one-vs-rest was ~20x
  slower than the whole DAGSVM cell, since each binary problem holds all samples; liblinear's
  dual solver draws coordinates from C rand(), whose global state makes results depend on thread
  timing.)
- ``rbf``: scikit-learn ``SVC`` with an RBF kernel (libsvm, one-vs-one inside) on standardised
  features, gamma = 1 / d (scikit-learn's ``'scale'`` for unit-variance features), kernel
  precomputed once per training set. Tests whether a linear boundary is what limits the
  small-m settings.
- one-vs-one voting needs no baseline code: ``DAGSVM.predict_ovo_votes`` uses the DAG's own pairs.

Kernels and scores are ``ordered_matmul`` products, so the numbers are the same on any BLAS.
"""

from __future__ import annotations

import numpy as np
from sklearn.svm import SVC, LinearSVC

from tactile_classify.core.dagsvm import _check_C_values
from tactile_common.core.exact import ordered_matmul


def _standardised(train, *others):
    mean, std = train.mean(0), train.std(0)
    scale = np.where(std > 0, std, 1.0)
    return [(a - mean) / scale for a in (train,) + others]


def fit_predict_ovr(X_dev, y_dev, X_val, y_val, X_test, C_grid, *, tol=1e-4, max_iter=2_000):
    """-> (test predictions (k,) labels, best C, val accuracies (G,))."""
    C_grid = np.sort(_check_C_values(C_grid))

    def clf(C):
        return LinearSVC(C=C, loss='squared_hinge', dual=False, intercept_scaling=10.0, tol=tol,
                         max_iter=max_iter)

    def predict(model, X):
        # LinearSVC.predict's BLAS product may round a near-tie differently on another CPU
        scores = ordered_matmul(X, model.coef_.T) + model.intercept_
        if scores.shape[1] == 1:
            return model.classes_[(scores[:, 0] > 0).astype(np.int64)]
        return model.classes_[np.argmax(scores, axis=1)]

    Xd, Xv = _standardised(np.asarray(X_dev, float), np.asarray(X_val, float))
    val = np.array([float(np.mean(predict(clf(C).fit(Xd, y_dev), Xv) == y_val)) for C in C_grid])
    best_C = float(C_grid[np.argmax(val)])
    Xt, Xs = _standardised(np.concatenate([X_dev, X_val]).astype(float), np.asarray(X_test, float))
    model = clf(best_C).fit(Xt, np.concatenate([y_dev, y_val]))
    return predict(model, Xs), best_C, val


def _rbf(Xa, Xb, gamma):
    # two slices (~1e-12 relative) are plenty for a squared distance that cancels anyway
    sq = (Xa ** 2).sum(1)[:, None] + (Xb ** 2).sum(1)[None, :] - 2.0 * ordered_matmul(Xa, Xb.T,
                                                                                      n_slices=2)
    return np.exp(-gamma * np.maximum(sq, 0.0))


def fit_predict_rbf(X_dev, y_dev, X_val, y_val, X_test, C_grid, *, tol=1e-3):
    """-> (test predictions (k,) labels, best C, val accuracies (G,))."""
    C_grid = np.sort(_check_C_values(C_grid))

    Xd, Xv = _standardised(np.asarray(X_dev, float), np.asarray(X_val, float))
    gamma = 1.0 / Xd.shape[1]
    K_dd, K_vd = _rbf(Xd, Xd, gamma), _rbf(Xv, Xd, gamma)
    val = np.array([SVC(kernel='precomputed', C=C, tol=tol).fit(K_dd, y_dev).score(K_vd, y_val)
                    for C in C_grid])
    best_C = float(C_grid[np.argmax(val)])
    X_tr = np.concatenate([X_dev, X_val])
    Xt, Xs = _standardised(np.asarray(X_tr, float), np.asarray(X_test, float))
    clf = SVC(kernel='precomputed', C=best_C, tol=tol).fit(_rbf(Xt, Xt, gamma),
                                                          np.concatenate([y_dev, y_val]))
    return clf.predict(_rbf(Xs, Xt, gamma)), best_C, val
