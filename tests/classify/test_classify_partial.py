"""Models of partial presses (tactile_classify.core.partial): a calibrated DAGSVM per depth bin."""

import numpy as np
import pytest

from tactile_classify.core.partial import DepthBinnedClassifier

pytestmark = pytest.mark.pure

EDGES = (0.0, 0.004, 0.010)


def frames(n_per_class=40, seed=0, M=4, d=8):
    """Class patterns that change with depth: shallow frames show class c on feature c, deep
    frames on feature c + M (a model of one bin is at chance on the other)."""
    rng = np.random.default_rng(seed)
    y = np.repeat(np.arange(M), 2 * n_per_class)
    depth = np.tile(np.r_[np.full(n_per_class, 0.002), np.full(n_per_class, 0.008)], M)
    X = rng.normal(0, 0.5, (len(y), d))
    deep = depth > 0.004
    X[np.arange(len(y)), np.where(deep, y + M, y)] += 2.0
    return X, y, depth


def fitted(**kw):
    X, y, d = frames(seed=0)
    Xv, yv, dv = frames(seed=1)
    return DepthBinnedClassifier(edges=EDGES, C_step_log2=4, **kw).fit(X, y, d, Xv, yv, dv)


def test_each_depth_gets_its_own_model():
    clf = fitted()
    X, y, d = frames(seed=2)
    assert len(clf.models_) == 2 and np.all(clf.best_C_ > 0)
    assert np.mean(clf.predict(X, d) == y) > 0.9
    # the deep model on shallow frames is at chance: the bins are not interchangeable
    shallow = d < 0.004
    assert np.mean(clf.models_[1].predict(X[shallow]) == y[shallow]) < 0.5


def test_probabilities_sum_to_one_and_share_one_pass_with_the_dag():
    clf = fitted()
    X, _, d = frames(seed=3)
    p = clf.predict_proba(X, d)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-12)
    labels, p2 = clf.predict_with_proba(X, d)
    np.testing.assert_array_equal(p2, p)
    np.testing.assert_array_equal(labels, clf.predict(X, d))
    assert not np.array_equal(clf.predict_proba(X, d, use='dev'), p)


def test_a_bin_without_some_classes_gives_them_the_absent_probability():
    X, y, d = frames(seed=0)
    Xv, yv, dv = frames(seed=1)
    keep = ~((d > 0.004) & (y == 3))           # class 3 never reaches the deep bin
    keepv = ~((dv > 0.004) & (yv == 3))
    clf = DepthBinnedClassifier(edges=EDGES, C_step_log2=4, absent_proba=1e-3).fit(
        X[keep], y[keep], d[keep], Xv[keepv], yv[keepv], dv[keepv])
    assert len(clf.bin_classes_[1]) == 3 and len(clf.classes_) == 4
    p = clf.predict_proba(X[d > 0.004], d[d > 0.004])
    np.testing.assert_allclose(p[:, 3], 1e-3)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-12)


def test_round_trip_through_plain_arrays_keeps_every_probability():
    clf = fitted()
    X, _, d = frames(seed=4)
    arrays = clf.to_arrays()
    assert all(isinstance(v, np.ndarray) or np.isscalar(v) for v in arrays.values())
    back = DepthBinnedClassifier.from_arrays(arrays)
    np.testing.assert_array_equal(back.predict_proba(X, d), clf.predict_proba(X, d))
    np.testing.assert_array_equal(back.predict(X, d), clf.predict(X, d))


def test_depths_outside_the_bins_and_bad_edges_are_rejected():
    clf = fitted()
    X, _, _ = frames()
    with pytest.raises(ValueError, match='outside the bins'):
        clf.predict_proba(X[:2], [0.0, 0.003])        # bins are (lo, hi]: 0 is outside
    with pytest.raises(ValueError, match='edges'):
        DepthBinnedClassifier(edges=(0.0, 0.0)).bin_of([0.001])
    with pytest.raises(ValueError, match='not fitted'):
        DepthBinnedClassifier().predict(X[:1], [0.005])
    with pytest.raises(ValueError, match="'final' or 'dev'"):
        clf.predict(X[:1], [0.005], use='best')
