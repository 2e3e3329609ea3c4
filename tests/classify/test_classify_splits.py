"""Perturbation splits: sizes (the paper's settings), disjointness, seeding, observation masks."""
import numpy as np
import pytest

from tactile_classify.core.splits import (
    PAPER_SETTINGS,
    n_of,
    observation_masks,
    perturbation_splits,
)

pytestmark = pytest.mark.pure

EXPECTED = {(40.0, 20.0): (144, 72), (20.0, 10.0): (72, 36), (10.0, 5.0): (36, 18),
            (6.0, 3.0): (22, 11), (2.0, 1.0): (7, 4), (0.67, 0.33): (2, 1)}


@pytest.mark.parametrize('dev_pct, val_pct', PAPER_SETTINGS)
def test_sizes_disjoint_cover(dev_pct, val_pct):
    splits = perturbation_splits(360, dev_pct / 100, val_pct / 100, n_splits=10, seed=3)
    assert len(splits) == 10
    n_dev, n_val = EXPECTED[(dev_pct, val_pct)]
    for s in splits:
        assert (len(s.dev), len(s.val), len(s.test)) == (n_dev, n_val, 360 - n_dev - n_val)
        assert (not set(s.dev) & set(s.val) and not set(s.dev) & set(s.test)
                and not set(s.val) & set(s.test))
        assert sorted(np.concatenate([s.dev, s.val, s.test]).tolist()) == list(range(360))


def test_paper_test_set_has_2304_observations():
    s = perturbation_splits()[0]
    perturbation = np.tile(np.arange(360), 16)        # 16 objects x 360 perturbations
    dev, val, test = observation_masks(perturbation, s)
    assert (dev.sum(), val.sum(), test.sum()) == (2304, 1152, 2304)


def test_seeded_and_nested():
    a, b = perturbation_splits(seed=5), perturbation_splits(seed=5)
    assert all(np.array_equal(x.dev, y.dev) and np.array_equal(x.val, y.val) for x, y in zip(a, b))
    c = perturbation_splits(seed=6)
    assert not np.array_equal(a[0].dev, c[0].dev)
    assert not np.array_equal(a[0].dev, a[1].dev)          # splits differ from each other
    small = perturbation_splits(360, 0.02, 0.01, seed=5)
    assert set(small[0].dev) <= set(a[0].dev)              # same permutation: nested sets


def test_masks_by_perturbation_on_a_subset_grid():
    perturbation = np.repeat(np.arange(0, 360, 9), 3)      # 40 poses present, 3 objects
    s = perturbation_splits(40, 0.4, 0.2, 1, seed=0)[0]
    dev, val, test = observation_masks(perturbation, s)
    assert (dev.sum(), val.sum(), test.sum()) == (16 * 3, 8 * 3, 16 * 3)
    for mask in (dev, val, test):                          # a pose never spans two sets
        others = np.unique(perturbation[~mask])
        assert not set(np.unique(perturbation[mask])) & set(others)


def test_rounding_rule():
    assert n_of(0.0067, 360) == 2 and n_of(0.0033, 360) == 1 and n_of(0.06, 360) == 22
    assert n_of(0.0001, 360) == 1                           # at least one perturbation


@pytest.mark.parametrize('kwargs, match', [
    (dict(dev_frac=0.7, val_frac=0.3), 'leave no test set'),
    (dict(dev_frac=0.0), 'dev_frac'),
    (dict(n_perturbations=2), 'at least 3'),
    (dict(n_splits=0), 'n_splits'),
    (dict(seed=1.5), 'seed must be an integer'),
])
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        perturbation_splits(**kwargs)
