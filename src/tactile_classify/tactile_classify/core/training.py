"""Train one DAGSVM on one split of a dataset: the step shared by ``train`` and the live demo."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tactile_classify.core.dagsvm import DAGSVM, default_C_grid, fit_with_validation
from tactile_classify.core.features import FeatureSpec, make_features
from tactile_classify.core.splits import Split, observation_masks, perturbation_splits


@dataclass
class TrainedModel:
    model: DAGSVM
    spec: FeatureSpec
    split: Split               # indices of the split units (perturbations, or observations)
    best_C: float
    test_accuracy: float | None
    summary: dict              # JSON-ready training summary stored beside the model


def train_on_split(dataset, spec: FeatureSpec, *, split_seed: int = 0, dev_frac: float = 0.40,
                   val_frac: float = 0.20, c_step: int = 2, operator=None,
                   standardize: bool = False) -> TrainedModel:
    """Fit a DAGSVM with C chosen on the validation set, retrained on development + validation.

    Observations are split by perturbation (as the paper does) when every observation has a
    perturbation index; a recorded bag has none (-1), so each observation is then its own unit.

    Args:
        dataset: TactileDataset-like (``raw``, ``labels`` (K,), ``perturbation`` (K,)).
        spec: the features to train on.
        operator: optional prebuilt measurement operator for ``spec`` (see ``make_features``).
        standardize: per-feature standardisation before the SVMs (default False: the paper's
            protocol; True is the ablation).
    """
    X = make_features(dataset, spec, operator)
    y = np.asarray(dataset.labels)
    pert = np.asarray(dataset.perturbation)
    by_perturbation = bool(np.all(pert >= 0))
    units = pert if by_perturbation else np.arange(len(y))
    split = perturbation_splits(len(np.unique(units)), dev_frac, val_frac, 1, split_seed)[0]
    dev, val, test = observation_masks(units, split)
    C_grid = default_C_grid(c_step)
    model, best_C, val_scores = fit_with_validation(X[dev], y[dev], X[val], y[val], C_grid,
                                                    standardize=standardize, patience=2)
    test_acc = float(model.score(X[test], y[test])) if test.any() else None
    summary = {'split_by': 'perturbation' if by_perturbation else 'observation',
               'split_seed': split_seed, 'dev_frac': dev_frac, 'val_frac': val_frac,
               'n_dev': int(dev.sum()), 'n_val': int(val.sum()), 'n_test': int(test.sum()),
               'best_C': best_C, 'standardize': bool(standardize),
               'C_grid': C_grid.tolist(),
               'best_C_on_grid_edge': bool(best_C in (C_grid.min(), C_grid.max())),
               'val_scores': [None if np.isnan(v) else float(v) for v in val_scores],
               'test_accuracy': test_acc, 'dataset_meta': getattr(dataset, 'meta', {})}
    return TrainedModel(model, spec, split, best_C, test_acc, summary)
