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


# ---------------------------------------------------------------- presses in time
#: the depth bins of the early-decision experiment (mm): finer where the press is shallow
DEPTH_EDGES_MM = (0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 9.95, 10.0)


@dataclass
class TrainedDepthBinned:
    model: object              # a fitted partial.DepthBinnedClassifier
    spec: FeatureSpec
    split: Split               # indices into the dataset's distinct perturbations
    summary: dict              # JSON-ready training summary stored beside the model


def press_frames_known(schedule) -> tuple[np.ndarray, np.ndarray]:
    """The arm's travel past the object's top per frame (F,) m, and which frames a classifier
    that knows it sees (F,) bool: pressing or holding, past the top (the experiment's 'known')."""
    from tactile_sim.core.press import HOLD, PRESS
    depth = np.asarray(schedule.depths, dtype=np.float64)
    return depth, np.isin(schedule.phases, (PRESS, HOLD)) & (depth > 0)


def one_frame_per_bin(valid: np.ndarray, depth: np.ndarray, edges_m, rng):
    """One random valid frame per press per depth bin: ((n,) press index, (n,) frame index).

    ``valid`` (S, F) bool, ``depth`` (F,) m. One frame per bin keeps the bins' training sets
    alike (a bin spans more frames where the press is slow) and the frames of a press apart."""
    edges = np.asarray(edges_m, dtype=np.float64)
    b = np.searchsorted(edges, depth, side='left') - 1
    ok = valid & ((b >= 0) & (b < edges.size - 1))[None, :]
    ss, ff = [], []
    for s in range(valid.shape[0]):
        for k in np.unique(b[ok[s]]).tolist():
            frames = np.flatnonzero(ok[s] & (b == k))
            ss.append(s)
            ff.append(int(frames[rng.integers(frames.size)]))
    return np.asarray(ss, dtype=np.int64), np.asarray(ff, dtype=np.int64)


def train_depth_binned(press_ds, spec: FeatureSpec, *, edges_m=None, split_seed: int = 0,
                       dev_frac: float = 0.40, val_frac: float = 0.20, c_step: int = 2,
                       seed: int = 0, threshold: float = 0.98,
                       progress=None) -> TrainedDepthBinned:
    """A :class:`~tactile_classify.core.partial.DepthBinnedClassifier` of presses in time,
    the bin chosen by the arm's travel past the object's top (the experiment's 'known' mode).

    Presses are split by perturbation (development / validation / test); each bin is trained on
    one random frame per development press in it (seeded by ``seed``), its C and calibrator
    chosen on the validation presses. On the validation presses (development-only models) the
    sequential rule's evidence weight is fitted; on the test presses the summary reports the
    single-frame accuracy at full depth and the sequential rule's decisions at ``threshold``.

    Args:
        press_ds: a ``tactile_sim.core.press.PressDataset`` whose frames are ``spec``'s
            features (``generate_press_dataset(transform=operator.apply)``).
        spec: the features; ``edges_m``: bin edges (default :data:`DEPTH_EDGES_MM`, scaled to
            the press depth when it is not 10 mm).
        progress: optional callable(bin index) after each bin.
    """
    from tactile_classify.core.early import SequentialRule, fit_evidence_weight
    from tactile_classify.core.partial import DepthBinnedClassifier

    X = press_ds.frames
    if X.shape[2] != spec.dim:
        raise ValueError(f'the press frames have {X.shape[2]} features, {spec.name} has '
                         f'{spec.dim}: simulate them through the measurement operator')
    sched = press_ds.schedule
    if edges_m is None:
        edges_m = np.asarray(DEPTH_EDGES_MM) * 1e-3 * (sched.profile.depth / 0.010)
    depth, seen = press_frames_known(sched)
    perts = np.unique(press_ds.perturbation)
    split = perturbation_splits(len(perts), dev_frac, val_frac, 1, split_seed)[0]
    dev, val, test = observation_masks(press_ds.perturbation, split, perts)
    rng = np.random.default_rng(np.random.SeedSequence([seed, split_seed]))
    y = press_ds.labels

    def frames(rows):
        s, f = one_frame_per_bin(np.broadcast_to(seen, (int(rows.sum()), len(depth))), depth,
                                 edges_m, rng)
        idx = np.flatnonzero(rows)[s]
        return X[idx, f].astype(np.float64), y[idx], depth[f]

    clf = DepthBinnedClassifier(edges=edges_m, C_step_log2=c_step)
    clf.fit(*frames(dev), *frames(val), progress=progress)

    def scored(rows, use):
        """(S, F, M) probabilities of every seen frame (uniform elsewhere), (S, F) DAG labels."""
        S, F, M = int(rows.sum()), len(depth), len(clf.classes_)
        P, dag = np.full((S, F, M), 1.0 / M), np.full((S, F), -1, dtype=np.int64)
        cols = np.flatnonzero(seen)
        Xr = X[rows][:, cols].reshape(-1, X.shape[2]).astype(np.float64)
        lab, prob = clf.predict_with_proba(Xr, np.tile(depth[cols], S), use=use)
        P[:, cols] = prob.reshape(S, cols.size, M)
        dag[:, cols] = np.searchsorted(clf.classes_, lab).reshape(S, cols.size)
        return P, dag

    valid = lambda rows: np.broadcast_to(seen, (int(rows.sum()), len(depth)))  # noqa: E731
    P_val, _ = scored(val, 'dev')
    y_val = np.searchsorted(clf.classes_, y[val])
    weight = fit_evidence_weight(P_val, y_val, valid(val))
    summary = {'kind': 'depth_binned', 'depth_from': 'arm travel past the object top',
               'split_by': 'perturbation', 'split_seed': split_seed, 'seed': seed,
               'dev_frac': dev_frac, 'val_frac': val_frac, 'n_dev_presses': int(dev.sum()),
               'n_val_presses': int(val.sum()), 'n_test_presses': int(test.sum()),
               'edges_m': [float(e) for e in edges_m], 'best_C': clf.best_C_.tolist(),
               'n_train': clf.n_train_.tolist(), 'evidence_weight': float(weight),
               'press_profile': {'depth': sched.profile.depth, 'press_s': sched.profile.press_s,
                                 'hold_s': sched.profile.hold_s,
                                 'release_s': sched.profile.release_s,
                                 'approach_s': sched.profile.approach_s,
                                 'shape': sched.profile.shape},
               'rate_hz': sched.rate_hz, 'dataset_meta': dict(press_ds.meta)}
    if test.any():
        P, dag = scored(test, 'final')
        y_test = np.searchsorted(clf.classes_, y[test])
        full = int(np.flatnonzero(seen)[-1])
        tso = press_ds.time_since_onset[test]
        r = SequentialRule(threshold=threshold, weight=weight).decide_batch(
            P, tso, valid(test) & (tso >= 0))
        correct = r['decided'] & (r['label'] == y_test)
        times = r['time'][r['decided']] * 1e3
        summary['test'] = {
            'frame_accuracy_at_full_depth': float(np.mean(dag[:, full] == y_test)),
            'sequential_threshold': float(threshold),
            'presses_decided': float(np.mean(r['decided'])),
            'presses_correct': float(np.mean(correct)),
            'median_decision_ms': float(np.median(times)) if times.size else None}
    return TrainedDepthBinned(clf, spec, split, summary)
