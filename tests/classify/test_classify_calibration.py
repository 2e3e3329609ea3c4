"""Class probabilities from the DAGSVM's pair scores (tactile_classify.core.calibration)."""

import itertools

import numpy as np
import pytest

from tactile_classify.core.calibration import (
    PairwiseCouplingCalibrator,
    SoftmaxCalibrator,
    class_margins,
    couple,
    expected_calibration_error,
    fit_sigmoid,
    pair_scores,
    reliability_curve,
)
from tactile_classify.core.dagsvm import DAGSVM

pytestmark = pytest.mark.pure


def blobs(n_per_class=60, M=5, d=6, spread=1.4, seed=0):
    rng = np.random.default_rng(seed)
    centres = rng.normal(0, 2.0, (M, d))
    X = np.concatenate([c + spread * rng.standard_normal((n_per_class, d)) for c in centres])
    return X, np.repeat(np.arange(M), n_per_class)


def coupling_objective(p, R):
    M = len(p)
    return sum((R[j, i] * p[i] - R[i, j] * p[j]) ** 2 for i in range(M) for j in range(M) if i != j)


def test_two_classes_couple_to_the_pairwise_probability():
    R = np.array([[[0.5, 0.8], [0.2, 0.5]]])
    np.testing.assert_allclose(couple(R), [[0.8, 0.2]], atol=1e-12)


def test_consistent_pairwise_probabilities_give_back_the_class_probabilities():
    p = np.array([0.5, 0.3, 0.15, 0.05])
    R = p[:, None] / (p[:, None] + p[None, :])
    np.testing.assert_allclose(couple(R[None])[0], p, atol=1e-12)


def test_inconsistent_three_class_example_is_the_constrained_minimiser():
    # r_01 = 0.7, r_02 = 0.6, r_12 = 0.2: no p makes them all ratios p_i / (p_i + p_j)
    R = np.array([[0.5, 0.7, 0.6], [0.3, 0.5, 0.2], [0.4, 0.8, 0.5]])
    p = couple(R[None])[0]
    assert p.sum() == pytest.approx(1.0) and np.all(p >= 0)
    # brute force over the simplex (step 1e-3), then compare objectives
    a, b = np.meshgrid(np.arange(0, 1.0005, 0.001), np.arange(0, 1.0005, 0.001))
    q = np.stack([a.ravel(), b.ravel(), 1 - a.ravel() - b.ravel()])
    q = q[:, q[2] >= -1e-12]
    obj = sum((R[j, i] * q[i] - R[i, j] * q[j]) ** 2 for i in range(3) for j in range(3) if i != j)
    best = q[:, np.argmin(obj)]
    np.testing.assert_allclose(p, best, atol=2e-3)
    assert coupling_objective(p, R) <= coupling_objective(best, R) + 1e-12
    # the closed form: the KKT system [[Q, 1], [1^T, 0]] [p; b] = [0; 1] written out by hand
    Q = np.array([[0.3 ** 2 + 0.4 ** 2, -0.3 * 0.7, -0.4 * 0.6],
                  [-0.7 * 0.3, 0.7 ** 2 + 0.8 ** 2, -0.8 * 0.2],
                  [-0.6 * 0.4, -0.2 * 0.8, 0.6 ** 2 + 0.2 ** 2]])
    K = np.block([[Q, np.ones((3, 1))], [np.ones((1, 3)), np.zeros((1, 1))]])
    np.testing.assert_allclose(p, np.linalg.solve(K, [0, 0, 0, 1])[:3], atol=1e-12)


def test_platt_sigmoid_recovers_a_logistic_model():
    rng = np.random.default_rng(1)
    f = rng.normal(0, 2, 20_000)
    positive = rng.random(f.size) < 1 / (1 + np.exp(-1.5 * f + 0.5))
    A, B = fit_sigmoid(f, positive)
    assert A == pytest.approx(-1.5, abs=0.08) and B == pytest.approx(0.5, abs=0.08)


def test_platt_sigmoid_stays_finite_on_separable_scores():
    A, B = fit_sigmoid(np.array([-2.0, -1.0, 1.0, 2.0]), np.array([False, False, True, True]))
    assert np.isfinite(A) and np.isfinite(B) and A < 0


@pytest.mark.parametrize('maker', [
    lambda: PairwiseCouplingCalibrator(sharpen=False), lambda: PairwiseCouplingCalibrator(),
    lambda: SoftmaxCalibrator(), lambda: SoftmaxCalibrator(aggregate='votes')],
    ids=['coupling', 'coupling+sharpness', 'softmax-margin', 'softmax-votes'])
def test_probabilities_are_distributions_over_the_dag_classes(maker):
    X, y = blobs()
    model = DAGSVM(C=1.0).fit(X[::2], y[::2])
    cal = maker().fit(pair_scores(model, X[1::2]), y[1::2])
    p = cal.predict_proba(pair_scores(model, X))
    assert p.shape == (len(X), 5) and np.all(p >= 0)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-12)
    assert np.array_equal(cal.classes_, model.classes_)


def test_coupled_argmax_agrees_with_the_dag_decision_on_almost_every_sample():
    X, y = blobs(n_per_class=120, seed=2)
    model = DAGSVM(C=1.0).fit(X[::3], y[::3])
    cal = PairwiseCouplingCalibrator().fit(pair_scores(model, X[1::3]), y[1::3])
    test = X[2::3]
    agree = np.mean(cal.predict(pair_scores(model, test)) == model.predict(test))
    # measured 0.96 here (200 samples, DAG accuracy 0.855): the two differ only where the pairwise
    # votes are ambiguous
    assert agree >= 0.95


def test_sharpness_reduces_the_held_out_log_loss_of_coupling():
    X, y = blobs(n_per_class=200, M=8, spread=1.8, seed=3)
    model = DAGSVM(C=1.0).fit(X[::3], y[::3])
    S_val, S_test = pair_scores(model, X[1::3]), pair_scores(model, X[2::3])
    plain = PairwiseCouplingCalibrator(sharpen=False).fit(S_val, y[1::3])
    sharp = PairwiseCouplingCalibrator().fit(S_val, y[1::3])
    nll = [-np.mean(np.log(c.predict_proba(S_test)[np.arange(len(S_test)), y[2::3]]))
           for c in (plain, sharp)]
    assert sharp.beta_ > 1.0 and nll[1] < nll[0]
    np.testing.assert_array_equal(plain.predict(S_test), sharp.predict(S_test))


def test_calibrators_round_trip_through_plain_arrays():
    X, y = blobs()
    model = DAGSVM(C=1.0).fit(X, y)
    S = pair_scores(model, X)
    c = PairwiseCouplingCalibrator().fit(S, y)
    arrays = c.to_arrays()
    assert all(isinstance(v, np.ndarray) or np.isscalar(v) for v in arrays.values())
    back = PairwiseCouplingCalibrator.from_arrays(**arrays)
    np.testing.assert_array_equal(back.predict_proba(S), c.predict_proba(S))
    s = SoftmaxCalibrator(aggregate='votes').fit(S, y)
    np.testing.assert_array_equal(SoftmaxCalibrator.from_arrays(**s.to_arrays()).predict_proba(S),
                                  s.predict_proba(S))


def test_class_margins_orient_each_pair_towards_its_class():
    S = np.array([[2.0, -1.0, 0.5]])        # pairs (0, 1), (0, 2), (1, 2)
    np.testing.assert_allclose(class_margins(S, 3), [[(2 - 1) / 2, (-2 + 0.5) / 2, (1 - 0.5) / 2]])
    np.testing.assert_array_equal(class_margins(S, 3, 'votes'), [[1, 1, 1]])


def test_two_class_models_give_one_pair_score_favouring_the_lower_class():
    X, y = blobs(M=2)
    model = DAGSVM(C=1.0).fit(X, y)
    S = pair_scores(model, X)
    assert S.shape == (len(X), 1)
    np.testing.assert_array_equal(np.where(S[:, 0] > 0, 0, 1), model.predict(X))


def test_ece_of_known_cases():
    y = np.zeros(10, dtype=int)
    p80 = np.tile([0.8, 0.2], (10, 1))
    wrong_two = np.array([0] * 8 + [1] * 2)
    # confidence 0.8 and 8 of 10 right: calibrated
    assert expected_calibration_error(p80, wrong_two) == pytest.approx(0.0, abs=1e-12)
    # confidence 0.9, 6 of 10 right: ECE 0.3
    p90 = np.tile([0.9, 0.1], (10, 1))
    assert expected_calibration_error(p90, np.array([0] * 6 + [1] * 4)) == pytest.approx(0.3)
    # two bins: half at 0.6 all right (gap 0.4), half at 1.0 all right (gap 0): 0.2
    p = np.concatenate([np.tile([0.6, 0.4], (5, 1)), np.tile([1.0, 0.0], (5, 1))])
    assert expected_calibration_error(p, y) == pytest.approx(0.2)
    curve = reliability_curve(p, y, n_bins=10)
    assert curve['count'].sum() == 10 and curve['count'][5] == 5 and curve['count'][9] == 5
    assert np.isnan(curve['accuracy'][0]) and curve['confidence'][9] == 1.0


def test_bad_inputs_are_rejected():
    c = PairwiseCouplingCalibrator()
    with pytest.raises(ValueError, match='not fitted'):
        c.predict_proba(np.zeros((1, 3)))
    with pytest.raises(ValueError, match='pair scores'):
        c.fit(np.zeros((4, 2)), [0, 1, 2, 0])
    with pytest.raises(ValueError, match='NaN'):
        c.fit(np.full((3, 3), np.nan), [0, 1, 2])
    with pytest.raises(ValueError, match='labels not in classes'):
        PairwiseCouplingCalibrator(classes=np.arange(3)).fit(np.zeros((2, 3)), [0, 5])
    with pytest.raises(ValueError, match='class indices'):
        expected_calibration_error(np.full((2, 2), 0.5), np.array([0, 2]))
    with pytest.raises(ValueError, match='aggregate'):
        class_margins(np.zeros((1, 3)), 3, 'mean')


def test_pair_order_matches_the_dagsvm():
    # the coupling reads pair p as (i, j) of the DAGSVM's pairs_ in that order
    X, y = blobs(M=4)
    model = DAGSVM(C=1.0).fit(X, y)
    assert [tuple(p) for p in model.pairs_.tolist()] == list(itertools.combinations(range(4), 2))
