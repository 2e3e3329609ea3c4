"""DAGSVM: DAG elimination, agreement with scikit-learn, libsvm training, model selection,
errors."""
import subprocess
import sys

import numpy as np
import pytest
from sklearn.svm import SVC

from tactile_classify.core.dagsvm import (
    DAGSVM,
    dag_decide,
    default_C_grid,
    fit_with_validation,
    pair_index_matrix,
    pair_list,
    saturation_C,
    search_C,
)
from tactile_common.core.exact import exact_gram, quantise_rows

from helpers.sklearn_checks import parametrize_with_checks

pytestmark = pytest.mark.pure


def blobs(n_classes=4, n_per=40, d=5, spread=0.3, seed=0):
    rng = np.random.default_rng(seed)
    centres = rng.normal(0, 3, (n_classes, d))
    X = np.concatenate([c + spread * rng.normal(size=(n_per, d)) for c in centres])
    y = np.repeat(np.arange(n_classes), n_per)
    return X, y


def hand_model():
    """3 classes on a line: class 0 at x < -1, class 1 in between, class 2 at x > 1.
    Pair (0,1): 0 if x < -1; pair (0,2): 0 if x < 0; pair (1,2): 1 if x < 1."""
    return DAGSVM.from_arrays(np.array([10, 20, 30]), np.array([[-1.0], [-1.0], [-1.0]]),
                              np.array([-1.0, 0.0, 1.0]))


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
    assert np.array_equal(winner, dag_decide(m.decision_function(X), 6))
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
    np.testing.assert_allclose(m.decision_function(Xt), svc.decision_function(Xs), rtol=1e-3,
                               atol=1e-3)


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


def test_dag_rule_on_libsvm_ovo_scores_on_overlapping_data():
    """Our predictions = the DAG rule applied to SVC(ovo)'s own pair scores.

    DAGSVM trains on its features rounded to the fixed-point grid of ``quantise_rows``; on that
    grid every dot product is exact, so libsvm's own kernel sees the very Gram DAGSVM solves."""
    X_all, y_all = blobs(n_classes=6, n_per=60, spread=2.5, seed=3)
    X, y, Xt = X_all[::2], y_all[::2], X_all[1::2]
    for C in (0.1, 10.0):
        m = DAGSVM(C=C).fit(X, y)
        svc = SVC(kernel='linear', C=C, decision_function_shape='ovo').fit(quantise_rows(X), y)
        assert np.array_equal(m.predict(Xt), svc.classes_[dag_decide(svc.decision_function(Xt), 6)])
        np.testing.assert_allclose(m.decision_function(Xt), svc.decision_function(Xt), atol=1e-8)


def test_single_frame_and_batch_paths_are_one_rule():
    rng = np.random.default_rng(0)
    for M in (2, 3, 7, 16):
        scores = rng.normal(size=(300, M * (M - 1) // 2))
        winner, path = dag_decide(scores, M, return_path=True)
        for k in range(0, 300, 7):
            w1, p1 = dag_decide(scores[k:k + 1], M, return_path=True)
            assert w1[0] == winner[k] and np.array_equal(p1[0], path[k])


def test_evaluator_cached_at_fit_and_used_for_one_frame():
    X, y = blobs(n_classes=5, spread=1.5, seed=4)
    m = DAGSVM(C=1.0).fit(X, y)
    W, b = m._W, m._b
    assert [m.predict(X[k:k + 1])[0] for k in range(len(X))] == m.predict(X).tolist()
    assert m._W is W and m._b is b            # nothing rebuilt per call
    np.testing.assert_allclose(m.decision_function(X), X @ W.T + b)


def test_gram_sliced_fit_equals_direct_fit():
    X_all, y_all = blobs(n_classes=4, n_per=60, spread=2.5, seed=9)
    X, y, Xv, yv = X_all[::2], y_all[::2], X_all[1::2], y_all[1::2]
    Xa = np.concatenate([X, Xv])
    grid = default_C_grid(4)
    direct = fit_with_validation(X, y, Xv, yv, grid, patience=2)
    sliced = fit_with_validation(X, y, Xv, yv, grid, patience=2, gram=exact_gram(Xa))
    assert direct[1] == sliced[1]
    np.testing.assert_array_equal(direct[2], sliced[2])
    np.testing.assert_allclose(direct[0].coef_, sliced[0].coef_, rtol=1e-9, atol=1e-12)
    with pytest.raises(ValueError, match='cannot be combined with standardize'):
        fit_with_validation(X, y, Xv, yv, grid, standardize=True, gram=Xa @ Xa.T)


def test_paper_protocol_is_the_default():
    assert DAGSVM().standardize is False
    m = DAGSVM().fit(*blobs(n_classes=3, seed=6))
    assert np.all(m.mean_ == 0) and np.all(m.scale_ == 1)
    grid = default_C_grid()                      # relative: C = 2^k / mean ||x||^2
    assert grid[0] == 2.0 ** -15 and grid[-1] == 2.0 ** 15


def test_saturation_point_and_the_plateau_shortcut():
    X_all, y_all = blobs(n_classes=4, n_per=60, spread=2.0, seed=11)
    X, y, Xv, yv = X_all[::2] * 1e-3, y_all[::2], X_all[1::2] * 1e-3, y_all[1::2]
    K = X @ X.T
    sat = saturation_C(K, y, 4)
    below = DAGSVM(C=0.5 * sat, tol=1e-8).fit(X, y)
    above = DAGSVM(C=8 * sat, tol=1e-8).fit(X, y)
    from tactile_classify.core.dagsvm import fit_gram
    for C, saturated in ((0.5 * sat, True), (8 * sat, False)):
        dual, _, _ = fit_gram(K, y, 4, C, tol=1e-8)
        on_pair = np.abs(dual[:, :]) > 0
        assert np.allclose(np.abs(dual[on_pair]), C) == saturated
        assert on_pair.sum(1).tolist() == [60] * 6 or not saturated
    # below the saturation point the decision does not depend on C
    for C in (1e-3 * sat, 0.1 * sat):
        assert np.array_equal(DAGSVM(C=C).fit(X, y).predict(Xv), below.predict(Xv))
    assert not np.array_equal(above.predict(X),
                              below.predict(X)) or above.score(X, y) >= below.score(X, y)
    # the search fits one plateau C only, and scores as a full search does
    full = [DAGSVM(C=C).fit(X, y).score(Xv, yv) for C in default_C_grid() / np.mean(np.diag(K))]
    _, _, val = fit_with_validation(X, y, Xv, yv, default_C_grid())
    seen = ~np.isnan(val)
    np.testing.assert_allclose(val[seen], np.asarray(full)[seen])


def test_search_stops_at_a_perfect_score():
    grid, evaluate, seen = _scripted([0.5, 1.0, 1.0, 0.9])
    best_C, scores = search_C(grid, evaluate, max_score=1.0)
    assert best_C == 2.0 and len(seen) == 2 and np.isnan(scores[2:]).all()


@pytest.mark.processes
def test_tactile_classify_imports_nothing_heavy():
    code = ('import sys, tactile_classify.core.model_io, tactile_classify.core.training; '
            'print(sorted(m for m in ("numba", "sklearn", "scipy", "matplotlib") if m in '
            'sys.modules))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == '[]'


def test_standardisation_fitted_on_training_data_only():
    X, y = blobs(n_classes=3, seed=6)
    X = X * np.array([1.0, 100.0, 0.01, 1.0, 5.0])
    m = DAGSVM(standardize=True).fit(X[:90], y[:90])
    np.testing.assert_allclose(m.mean_, X[:90].mean(0))
    np.testing.assert_allclose(m.scale_, X[:90].std(0))
    before = m.predict(X[90:]).copy()
    m.predict(X[90:] * 1000)                       # predicting never refits the scaling
    np.testing.assert_allclose(m.mean_, X[:90].mean(0))
    assert np.array_equal(m.predict(X[90:]), before)
    # with standardisation, rescaling a feature does not change the model's predictions
    m2 = DAGSVM(standardize=True).fit(X[:90] * np.array([7.0, 1, 1, 1, 1]), y[:90])
    assert np.array_equal(m2.predict(X[90:] * np.array([7.0, 1, 1, 1, 1])), before)


def test_constant_feature_is_left_unscaled():
    X, y = blobs(n_classes=2, seed=7)
    X[:, 0] = 3.0
    m = DAGSVM(standardize=True).fit(X, y)
    assert m.scale_[0] == 1.0 and np.all(np.isfinite(m.coef_))


def test_grid_search_picks_best_validation_C_and_retrains_on_dev_plus_val():
    X_all, y_all = blobs(n_classes=4, n_per=60, spread=2.5, seed=8)
    X, y, Xv, yv = X_all[::2], y_all[::2], X_all[1::2], y_all[1::2]
    grid = default_C_grid(4)[:4]
    kw = dict(tol=1e-8, max_iter=10 ** 7)
    model, best_C, val = fit_with_validation(X, y, Xv, yv, grid, relative_C=False, **kw)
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
    _, best_C, val = fit_with_validation(X, y, Xv, yv, default_C_grid(1), patience=1,
                                         relative_C=False)
    finite = val[~np.isnan(val)]
    assert best_C in default_C_grid(1)
    if np.isnan(val).any():
        first_nan = int(np.argmax(np.isnan(val)))
        assert np.isnan(val[first_nan:]).all() and finite[-1] < finite.max()


def _scripted(values):
    grid = 2.0 ** np.arange(len(values))
    table = dict(zip(grid.tolist(), values))
    seen = []

    def evaluate(C):
        seen.append(C)
        return table[C]
    return grid, evaluate, seen


def test_early_stopping_resets_on_an_equal_score():
    """The docstring's rule: stop after `patience` CONSECUTIVE scores below the best. An equal
    score breaks the run (counting across it would stop here at C = 2^3)."""
    grid, evaluate, seen = _scripted([0.5, 0.4, 0.5, 0.4, 0.6, 0.3, 0.3, 0.9])
    best_C, scores = search_C(grid, evaluate, patience=2)
    assert best_C == 2.0 ** 4 and len(seen) == 7          # stops after 0.3, 0.3; never sees 0.9
    assert np.isnan(scores[7]) and scores[4] == 0.6


def test_search_ties_go_to_the_smallest_C_and_visit_ascending():
    grid, evaluate, seen = _scripted([0.2, 0.7, 0.7, 0.1])
    best_C, scores = search_C(grid[::-1], evaluate)          # any order in, ascending visits
    assert seen == sorted(seen) and best_C == 2.0 and scores.tolist() == [0.1, 0.7, 0.7, 0.2]


def test_deterministic_bytes():
    X, y = blobs(n_classes=4, spread=1.5, seed=12)
    a, b = DAGSVM(C=2.0).fit(X, y), DAGSVM(C=2.0).fit(X, y)
    assert (a.coef_.tobytes() == b.coef_.tobytes()
            and a.intercept_.tobytes() == b.intercept_.tobytes())


def test_string_labels():
    X, y = blobs(n_classes=3, seed=13)
    names = np.array(['a', 'b', 'c'])[y]
    m = DAGSVM().fit(X, names)
    assert m.score(X, names) == 1.0 and set(m.predict(X)) == {'a', 'b', 'c'}


@pytest.mark.parametrize('X, y, match', [
    (np.zeros((0, 3)), np.zeros(0), '0 sample'),
    (np.ones((5, 3)), np.zeros(5), 'only one class'),
    (np.ones((5, 3)), np.zeros(4), 'inconsistent numbers of samples'),
    (np.full((4, 2), np.nan), np.array([0, 0, 1, 1]), 'NaN'),
    (np.ones(4), np.array([0, 0, 1, 1]), '2D array'),
])
def test_fit_rejects_bad_training_data(X, y, match):
    with pytest.raises(ValueError, match=match):
        DAGSVM().fit(X, y)


def test_bad_C_and_unfitted():
    X, y = blobs(n_classes=2)
    with pytest.raises(ValueError, match='C must be'):
        DAGSVM(C=0).fit(X, y)
    with pytest.raises(ValueError, match='positive'):
        fit_with_validation(X, y, X, y, [1.0, -1.0])
    with pytest.raises(ValueError, match='not fitted'):
        DAGSVM().predict(X)


def test_predict_time_errors():
    X, y = blobs(n_classes=3)
    m = DAGSVM().fit(X, y)
    with pytest.raises(ValueError, match='X has 4 features, but DAGSVM is expecting 5 features'):
        m.predict(X[:, :4])
    with pytest.raises(ValueError, match=r'labels unseen in training: \[7\]'):
        m.score(X, np.where(y == 2, 7, y))
    with pytest.raises(ValueError, match='unseen in development set'):
        fit_with_validation(X[y < 2], y[y < 2], X, y, [1.0])
    with pytest.raises(ValueError, match='empty validation set'):
        fit_with_validation(X, y, X[:0], y[:0], [1.0])


# The one check DAGSVM fails, and why. check_classifiers_train asserts that, for M > 2 classes,
# decision_function has shape (n, M) and its argmax equals predict (sklearn's one-vs-rest shape).
# A DAG's decision is not an argmax of per-class scores: decision_function returns the M(M-1)/2
# pair scores, exactly as SVC(decision_function_shape='ovo') does (and matches SVC's sign for M =
# 2).
EXPECTED_FAILED_CHECKS = {
    'check_classifiers_train': 'decision_function returns the M(M-1)/2 pair scores of '
                               "SVC(decision_function_shape='ovo'); the DAG decision is not their "
                               'argmax',
}


@parametrize_with_checks([DAGSVM()], EXPECTED_FAILED_CHECKS)
def test_sklearn_estimator_checks(estimator, check):
    check(estimator)
