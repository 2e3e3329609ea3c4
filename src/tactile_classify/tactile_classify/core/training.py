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
    calibrator: object | None = None   # class-probability calibrator (calibrate=...), or None


def chain_features(dataset, spec: FeatureSpec, chain, operator=None) -> tuple[np.ndarray, float]:
    """Compressed features measured through a skin's measurement chain.

    Args:
        dataset: TactileDataset-like (``raw[64]`` (K, 64, 64) float32 newtons).
        spec: a 'compressed' FeatureSpec.
        chain: a tactile_cs ChainSpec; observation k is frame k of the chain (its noise draw).
        operator: optional prebuilt measurement operator for ``spec`` (same checksum).
    Returns:
        (X (K, m) float64 in the software's y units, fraction of measurements that saturated)
    """
    from tactile_cs.core.chain import MeasurementChain

    if spec.kind != 'compressed':
        raise ValueError(f'a measurement chain applies to compressed features, not {spec.name}')
    if operator is None:
        operator = spec.measurement.build()
    elif operator.spec.checksum != spec.measurement.checksum:
        raise ValueError(f"operator {operator.spec.fingerprint} does not match the feature "
                         f"spec's {spec.measurement.fingerprint}")
    if 64 not in dataset.raw:
        raise ValueError(f'{spec.name} features need the 64x64 raw images; the dataset has '
                         f'resolutions {sorted(dataset.raw)}')
    images = dataset.raw[64]
    out = MeasurementChain(chain, operator).measure(images.reshape(images.shape[0], -1))
    return np.asarray(out.y, dtype=np.float64), float(out.clipped.mean())


def train_on_split(dataset, spec: FeatureSpec, *, split_seed: int = 0, dev_frac: float = 0.40,
                   val_frac: float = 0.20, c_step: int = 2, operator=None,
                   standardize: bool = False, chain=None,
                   calibrate: str | None = None) -> TrainedModel:
    """Fit a DAGSVM with C chosen on the validation set, retrained on development + validation.

    Observations are split by perturbation (as the paper does) when every observation has a
    perturbation index; a recorded bag has none (-1), so each observation is then its own unit.

    Args:
        dataset: TactileDataset-like (``raw``, ``labels`` (K,), ``perturbation`` (K,)).
        spec: the features to train on.
        operator: optional prebuilt measurement operator for ``spec`` (see ``make_features``).
        standardize: per-feature standardisation before the SVMs (default False: the paper's
            protocol; True is the ablation).
        chain: optional tactile_cs ChainSpec: measure the compressed features through this
            skin measurement chain (noise, gains, ADC); None or the ideal chain: ``Phi x``.
        calibrate: None, or a calibration method ('pairwise_coupling', 'softmax'): fitted on the
            validation scores of a development-only DAGSVM at the chosen C (libsvm's recipe, as
            ``partial.DepthBinnedClassifier``); its expected calibration error and negative
            log-likelihood on the test set (the final model's scores) go to the summary.
    """
    chained = chain is not None and not chain.is_ideal
    if chained:
        X, clipped = chain_features(dataset, spec, chain, operator)
    else:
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
    calibrator = None
    if calibrate is not None:
        from tactile_classify.core.calibration import (
            expected_calibration_error,
            fit_calibrator,
            negative_log_likelihood,
            pair_scores,
        )
        dev_model = DAGSVM(C=best_C, standardize=standardize).fit(X[dev], y[dev])
        calibrator = fit_calibrator(calibrate, pair_scores(dev_model, X[val]), y[val],
                                    model.classes_)
        cal = {'method': calibrate, 'fitted_on': 'validation scores of the development-only '
                                                 'model at the chosen C'}
        if test.any():
            proba = calibrator.predict_proba(pair_scores(model, X[test]))
            y_idx = np.searchsorted(model.classes_, y[test])
            cal.update(test_ece=expected_calibration_error(proba, y_idx),
                       test_nll=negative_log_likelihood(proba, y_idx))
        summary['calibration'] = cal
    if chained:
        summary.update(chain=chain.to_dict(), chain_fingerprint=chain.fingerprint,
                       chain_clipped_fraction=clipped)
        # the model's measurement spec names the chain, so a classifier can refuse another one
        spec = FeatureSpec.compressed(spec.measurement.with_chain(chain))
    return TrainedModel(model, spec, split, best_C, test_acc, summary, calibrator)
