"""Train / validation / test splits by perturbation, as in the paper (Sec. "Data sets").

A split draws perturbations, not observations: all 16 objects' observations of a development
perturbation are development observations, and so on. So an object is never tested at a pose
it was trained on, and every set is class-balanced.

Rounding: the set sizes are ``max(1, floor(frac * n + 0.5))`` whole perturbations (round half up),
e.g. for n = 360: 40/20 % -> 144/72 (test 144, i.e. 2,304 observations), 20/10 % -> 72/36,
10/5 % -> 36/18, 6/3 % -> 22/11, 2/1 % -> 7/4, 0.67/0.33 % -> 2/1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# The paper's settings: (development %, validation %); "training size" = their sum.
PAPER_SETTINGS = ((40.0, 20.0), (20.0, 10.0), (10.0, 5.0), (6.0, 3.0), (2.0, 1.0), (0.67, 0.33))


@dataclass(frozen=True)
class Split:
    """Perturbation indices (sorted int64 arrays, disjoint) of one split."""
    dev: np.ndarray
    val: np.ndarray
    test: np.ndarray


def n_of(frac: float, n: int) -> int:
    """Whole perturbations for a fraction: round half up, at least 1."""
    return max(1, math.floor(frac * n + 0.5))


def perturbation_splits(n_perturbations: int = 360, dev_frac: float = 0.40, val_frac: float = 0.20,
                        n_splits: int = 10, seed: int = 0) -> list[Split]:
    """Random splits of perturbation indices 0..n-1.

    Split s permutes the indices with ``default_rng(SeedSequence([seed, s]))``; dev is the first
    ``n_of(dev_frac)`` of that permutation, val the next ``n_of(val_frac)``, test the rest. The
    permutation does not depend on the fractions, so for one (seed, s) the smaller settings' dev
    and val sets are nested inside the larger ones' (paired comparisons across training sizes).

    Returns:
        ``n_splits`` Split objects.
    """
    for name, v in (('n_perturbations', n_perturbations), ('n_splits', n_splits), ('seed', seed)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise ValueError(f'{name} must be an integer, got {v!r}')
    if n_perturbations < 3:
        raise ValueError(f'need at least 3 perturbations (dev, val, test), got {n_perturbations}')
    if n_splits < 1 or seed < 0:
        raise ValueError(f'n_splits must be >= 1 and seed >= 0, got {n_splits}, {seed}')
    for name, f in (('dev_frac', dev_frac), ('val_frac', val_frac)):
        if not (0.0 < float(f) < 1.0):
            raise ValueError(f'{name} must lie in (0, 1), got {f!r}')
    n_dev, n_val = n_of(dev_frac, n_perturbations), n_of(val_frac, n_perturbations)
    if n_dev + n_val >= n_perturbations:
        raise ValueError(f'dev ({n_dev}) + val ({n_val}) perturbations leave no test set out of '
                         f'{n_perturbations}')
    splits = []
    for s in range(n_splits):
        perm = np.random.default_rng(np.random.SeedSequence([seed, s])).permutation(n_perturbations)
        splits.append(Split(dev=np.sort(perm[:n_dev]), val=np.sort(perm[n_dev:n_dev + n_val]),
                            test=np.sort(perm[n_dev + n_val:])))
    return splits


def observation_masks(perturbation: np.ndarray, split: Split,
                      perturbation_ids: np.ndarray | None = None):
    """Boolean masks (dev, val, test) over observations.

    Args:
        perturbation: (K,) int64 perturbation index of each observation.
        split: indices into ``perturbation_ids`` (default: the sorted unique values of
            ``perturbation``, so a dataset holding a subset of the 360-grid splits its own poses).
    Returns:
        three (K,) bool arrays.
    """
    perturbation = np.asarray(perturbation)
    ids = np.unique(perturbation) if perturbation_ids is None else np.asarray(perturbation_ids)
    return tuple(np.isin(perturbation, ids[part]) for part in (split.dev, split.val, split.test))
