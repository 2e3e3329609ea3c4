"""DAGSVM: DAG elimination, agreement with scikit-learn, solver exactness, model selection, errors."""
import numpy as np
import pytest
from sklearn.svm import SVC

from tactile_classify.core.dagsvm import (DAGSVM, dag_from_scores, default_C_grid, fit_path,
                                          fit_with_validation, pair_index_matrix, pair_list)


def blobs(n_classes=4, n_per=40, d=5, spread=0.3, seed=0):
    rng = np.random.default_rng(seed)
    centres = rng.normal(0, 3, (n_classes, d))
    X = np.concatenate([c + spread * rng.normal(size=(n_per, d)) for c in centres])
    y = np.repeat(np.arange(n_classes), n_per)
    return X, y


def hand_model():
    """3 classes on a line: class 0 at x < -1, class 1 in between, class 2 at x > 1.
    Pair (0,1): 0 if x < -1; pair (0,2): 0 if x < 0; pair (1,2): 1 if x < 1."""
    m = DAGSVM(C=1.0, standardize=False)
    m.classes_ = np.array([10, 20, 30])
    m.pairs_ = pair_list(3)
    m.coef_ = np.array([[-1.0], [-1.0], [-1.0]])
    m.intercept_ = np.array([-1.0, 0.0, 1.0])
    m.mean_, m.scale_ = np.zeros(1), np.ones(1)
    m.n_features_in_ = 1
    return m


def test_pair_order():
    assert pair_list(4).tolist() == [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]]
    t = pair_index_matrix(4)
    assert t[0, 3] == 2 and t[2, 3] == 5 and t[3, 0] == -1


def test_hand_made_dag_path():
    m = hand_model()
    X = np.array([[-2.0], [-0.5], [0.5], [2.0]])
    winner, evaluated = m.dag_path(X)
    # first node is always (first, last) = (0, 2) -> pair index 1
    assert evaluated[:, 0].tolist() == [1, 1, 1, 1]
    # x=-2: (0,2) keeps 0 -> (0,1) keeps 0.  x=-0.5: (0,2) keeps 0 -> (0,1) says 1.
    # x=0.5: (0,2) says 2 -> (1,2) says 1.   x=2: (0,2) says 2 -> (1,2) says 2.
    assert evaluated[:, 1].tolist() == [0, 0, 2, 2]
    assert winner.tolist() == [0, 1, 1, 2]
    assert m.predict(X).tolist() == [10, 20, 20, 30]
    assert evaluated.shape == (4, 2)          # M - 1 classifiers per sample, never all 3


def test_only_m_minus_1_classifiers_and_consistent_with_scores():
    X, y = blobs(n_classes=6, seed=1)
    m = DAGSVM(C=1.0).fit(X, y)
    winner, evaluated = m.dag_path(X)
    assert evaluated.shape == (len(X), 5)
    assert all(len(set(row)) == 5 for row in evaluated.tolist())   # 5 distinct of the 15
    assert np.array_equal(winner, dag_from_scores(m.decision_function(X), 6))
    # the winner takes part in the last evaluated pair
    last = m.pairs_[evaluated[:, -1]]
    assert np.all((last[:, 0] == winner) | (last[:, 1] == winner))


def test_agrees_with_sklearn_ovo_on_separated_data():
    X_all, y_all = blobs(n_classes=5, n_per=80, seed=2)
    X, y, Xt = X_all[::2], y_all[::2], X_all[1::2]
    m = DAGSVM(C=1.0, tol=1e-6, max_iter=10 ** 6).fit(X, y)
    svc = SVC(kernel='linear', C=1.0, tol=1e-6, decision_function_shape='ovo').fit(
        (X - m.mean_) / m.scale_, y)
    Xs = (Xt - m.mean_) / m.scale_
    assert np.array_equal(m.predict(Xt), svc.predict(Xs))
    assert np.array_equal(m.predict_ovo_votes(Xt), svc.predict(Xs))
    # same pair order and sign: > 0 favours the lower class
    np.testing.assert_allclose(m.decision_function(Xt), svc.decision_function(Xs), rtol=1e-3, atol=1e-3)


def test_binary_solver_matches_libsvm_on_overlapping_data():
    rng = np.random.default_rng(4)
    X = np.concatenate([rng.normal(0, 1, (60, 3)), rng.normal(0.8, 1, (60, 3))])
    y = np.repeat([0, 1], 60)
    for C in (0.05, 1.0, 10.0):
        m = DAGSVM(C=C, standardize=False, tol=1e-6, max_iter=10 ** 6).fit(X, y)
        s = SVC(kernel='linear', C=C, tol=1e-6).fit(X, y)
        assert m.converged_.all()
        # binary SVC's score favours classes_[1]; ours favours the first class of the pair
        np.testing.assert_allclose(m.coef_[0], -s.coef_[0], rtol=1e-4, atol=1e-4)
        np.testing.assert_allclose(m.intercept_[0], -s.intercept_[0], rtol=1e-4, atol=1e-4)


def test_warm_started_path_equals_cold_fits():
    X, y = blobs(n_classes=3, spread=2.0, seed=5)
    grid = [0.01, 0.1, 1.0, 10.0]
    path = fit_path(X, y, grid, tol=1e-6, max_iter=10 ** 6)
    for C, pm in zip(grid, path):
        cold = DAGSVM(C=C, tol=1e-6, max_iter=10 ** 6).fit(X, y)
        assert pm.C == C
        np.testing.assert_allclose(pm.coef_, cold.coef_, rtol=1e-3, atol=1e-3)


def test_standardisation_fitted_on_training_data_only():
    X, y = blobs(n_classes=3, seed=6)
    X = X * np.array([1.0, 100.0, 0.01, 1.0, 5.0])
    m = DAGSVM().fit(X[:90], y[:90])
    np.testing.assert_allclose(m.mean_, X[:90].mean(0))
    np.testing.assert_allclose(m.scale_, X[:90].std(0))
    before = m.predict(X[90:]).copy()
    m.predict(X[90:] * 1000)                       # predicting never refits the scaling
    np.testing.assert_allclose(m.mean_, X[:90].mean(0))
    assert np.array_equal(m.predict(X[90:]), before)
    # with standardisation, rescaling a feature does not change the model's predictions
    m2 = DAGSVM().fit(X[:90] * np.array([7.0, 1, 1, 1, 1]), y[:90])
    assert np.array_equal(m2.predict(X[90:] * np.array([7.0, 1, 1, 1, 1])), before)


def test_constant_feature_is_left_unscaled():
    X, y = blobs(n_classes=2, seed=7)
    X[:, 0] = 3.0
    m = DAGSVM().fit(X, y)
    assert m.scale_[0] == 1.0 and np.all(np.isfinite(m.coef_))


def test_grid_search_picks_best_validation_C_and_retrains_on_dev_plus_val():
    X_all, y_all = blobs(n_classes=4, n_per=60, spread=2.5, seed=8)
    X, y, Xv, yv = X_all[::2], y_all[::2], X_all[1::2], y_all[1::2]
    grid = default_C_grid(4)[:4]
    kw = dict(tol=1e-8, max_iter=10 ** 7)
    model, best_C, val = fit_with_validation(X, y, Xv, yv, grid, **kw)
    assert val.shape == grid.shape and np.all((val >= 0) & (val <= 1))
    expected = [DAGSVM(C=C, **kw).fit(X, y).score(Xv, yv) for C in grid]
    np.testing.assert_allclose(val, expected)
    assert best_C == grid[np.flatnonzero(val == val.max())[0]]   # smallest of the best
    ref = DAGSVM(C=best_C, **kw).fit(np.concatenate([X, Xv]), np.concatenate([y, yv]))
    np.testing.assert_array_equal(model.coef_, ref.coef_)
    assert model.C == best_C


def test_early_stopping_skips_larger_C():
    X_all, y_all = blobs(n_classes=4, n_per=60, spread=3.0, seed=10)
    X, y, Xv, yv = X_all[::2], y_all[::2], X_all[1::2], y_all[1::2]
    _, best_C, val = fit_with_validation(X, y, Xv, yv, default_C_grid(1), patience=1)
    finite = val[~np.isnan(val)]
    assert best_C in default_C_grid(1)
    if np.isnan(val).any():
        first_nan = int(np.argmax(np.isnan(val)))
        assert np.isnan(val[first_nan:]).all() and finite[-1] < finite.max()


def test_deterministic_bytes():
    X, y = blobs(n_classes=4, spread=1.5, seed=12)
    a, b = DAGSVM(C=2.0).fit(X, y), DAGSVM(C=2.0).fit(X, y)
    assert a.coef_.tobytes() == b.coef_.tobytes() and a.intercept_.tobytes() == b.intercept_.tobytes()


def test_string_labels():
    X, y = blobs(n_classes=3, seed=13)
    names = np.array(['a', 'b', 'c'])[y]
    m = DAGSVM().fit(X, names)
    assert m.score(X, names) == 1.0 and set(m.predict(X)) == {'a', 'b', 'c'}


@pytest.mark.parametrize('X, y, match', [
    (np.zeros((0, 3)), np.zeros(0), 'empty training set'),
    (np.ones((5, 3)), np.zeros(5), 'only one class'),
    (np.ones((5, 3)), np.zeros(4), 'y must have shape'),
    (np.full((4, 2), np.nan), np.array([0, 0, 1, 1]), 'NaN'),
    (np.ones(4), np.array([0, 0, 1, 1]), '2-D'),
])
def test_fit_rejects_bad_training_data(X, y, match):
    with pytest.raises(ValueError, match=match):
        DAGSVM().fit(X, y)


def test_bad_C_and_unfitted():
    X, y = blobs(n_classes=2)
    with pytest.raises(ValueError, match='C must be'):
        DAGSVM(C=0).fit(X, y)
    with pytest.raises(ValueError, match='positive'):
        fit_path(X, y, [1.0, -1.0])
    with pytest.raises(ValueError, match='not fitted'):
        DAGSVM().predict(X)


def test_predict_time_errors():
    X, y = blobs(n_classes=3)
    m = DAGSVM().fit(X, y)
    with pytest.raises(ValueError, match='feature count mismatch: model expects 5 features, X has 4'):
        m.predict(X[:, :4])
    with pytest.raises(ValueError, match=r'labels unseen in training: \[7\]'):
        m.score(X, np.where(y == 2, 7, y))
    with pytest.raises(ValueError, match='unseen in development set'):
        fit_with_validation(X[y < 2], y[y < 2], X, y, [1.0])
    with pytest.raises(ValueError, match='empty validation set'):
        fit_with_validation(X, y, X[:0], y[:0], [1.0])
