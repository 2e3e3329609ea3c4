"""Small compressed (SBHE) models for node tests, saved by ``save_model`` as the nodes load them."""

from __future__ import annotations

import numpy as np


def trained_model(directory, objects, seed: int = 11, m: int = 64, phi_seed: int = 0) -> str:
    """A DAGSVM trained on sbhe-``m`` (Phi seed ``phi_seed``) measurements of simulated presses
    of ``objects`` at every 24th pose; labels are global class ids. Returns the .npz path."""
    from tactile_classify.core.dagsvm import DAGSVM
    from tactile_classify.core.features import FeatureSpec
    from tactile_classify.core.model_io import save_model
    from tactile_cs.core.sbhe import make_operator
    from tactile_sim.core.dataset import generate_dataset
    from tactile_sim.core.objects import CLASS_NAMES
    ds = generate_dataset(list(objects), resolutions=(64,), perturbations=np.arange(0, 360, 24),
                          seed=seed, progress=False)
    op = make_operator('sbhe', n=4096, m=m, block_size=32, seed=phi_seed)
    y = np.array([CLASS_NAMES.index(ds.class_names[k]) for k in ds.labels])
    model = DAGSVM(C=0.05).fit(op.apply(ds.raw[64].reshape(len(ds), -1)), y)
    npz, _ = save_model(model, FeatureSpec.compressed(op.spec), f'{directory}/sbhe{m}',
                        class_names=CLASS_NAMES)
    return str(npz)


def tiny_model(path_stem, chain=None) -> str:
    """A DAGSVM on three classes of synthetic sbhe-64 (Phi seed 0) measurements, made in
    milliseconds without simulation: it loads like a real compressed model and labels every
    frame. ``chain`` (a tactile_cs ChainSpec) is the measurement chain its spec names (None:
    the ideal chain). Returns the .npz path."""
    from tactile_classify.core.dagsvm import DAGSVM
    from tactile_classify.core.features import FeatureSpec
    from tactile_classify.core.model_io import save_model
    from tactile_cs.core.sbhe import make_operator
    from tactile_sim.core.objects import CLASS_NAMES
    rng = np.random.default_rng(0)
    y = np.repeat([0, 1, 2], 30)
    X = rng.normal(0, 1e-3, (y.size, 64))
    X[:, 0] += 0.01 * y
    op = make_operator('sbhe', n=4096, m=64, block_size=32, seed=0)
    features = FeatureSpec.compressed(op.spec.with_chain(chain))
    npz, _ = save_model(DAGSVM(C=1.0).fit(X, y), features, path_stem,
                        class_names=CLASS_NAMES)
    return str(npz)


def calibrated_model(directory, objects, seed: int = 11, m: int = 64, phi_seed: int = 0) -> str:
    """As :func:`trained_model`, with a pairwise-coupling calibrator of class probabilities:
    the DAGSVM is fitted on every other pose of every 12th, the calibrator on the scores of the
    poses in between (held out). Returns the .npz path."""
    from tactile_classify.core.calibration import PairwiseCouplingCalibrator, pair_scores
    from tactile_classify.core.dagsvm import DAGSVM
    from tactile_classify.core.features import FeatureSpec
    from tactile_classify.core.model_io import save_model
    from tactile_cs.core.sbhe import make_operator
    from tactile_sim.core.dataset import generate_dataset
    from tactile_sim.core.objects import CLASS_NAMES
    ds = generate_dataset(list(objects), resolutions=(64,), perturbations=np.arange(0, 360, 12),
                          seed=seed, progress=False)
    op = make_operator('sbhe', n=4096, m=m, block_size=32, seed=phi_seed)
    X = op.apply(ds.raw[64].reshape(len(ds), -1))
    y = np.array([CLASS_NAMES.index(ds.class_names[k]) for k in ds.labels])
    fit = np.arange(len(y)) % 2 == 0
    model = DAGSVM(C=0.05).fit(X[fit], y[fit])
    calibrator = PairwiseCouplingCalibrator(classes=model.classes_).fit(
        pair_scores(model, X[~fit]), y[~fit])
    npz, _ = save_model(model, FeatureSpec.compressed(op.spec), f'{directory}/sbhe{m}_calibrated',
                        class_names=CLASS_NAMES, calibrator=calibrator)
    return str(npz)


def depth_binned_model(directory, objects, profile, rate_hz: float, perturbations,
                       edges_mm, seed: int = 11, m: int = 64, phi_seed: int = 0):
    """A DepthBinnedClassifier (``train_depth_binned``) of presses in time of ``objects`` at
    ``perturbations`` (the ``profile`` sampled at ``rate_hz``), bins ``edges_mm``, saved by
    ``save_depth_binned_model``. Returns (the .npz path, the training summary)."""
    from tactile_classify.core.features import FeatureSpec
    from tactile_classify.core.model_io import save_depth_binned_model
    from tactile_classify.core.training import train_depth_binned
    from tactile_cs.core.sbhe import make_operator
    from tactile_sim.core.press import generate_press_dataset, press_schedule
    op = make_operator('sbhe', n=4096, m=m, block_size=32, seed=phi_seed)
    ds = generate_press_dataset(list(objects), press_schedule(profile, rate_hz),
                                perturbations=perturbations, seed=seed, transform=op.apply,
                                progress=False)
    trained = train_depth_binned(ds, FeatureSpec.compressed(op.spec), seed=seed,
                                 edges_m=np.asarray(edges_mm) * 1e-3)
    npz, _ = save_depth_binned_model(trained.model, trained.spec,
                                     f'{directory}/sbhe{m}_depth_binned',
                                     class_names=ds.class_names, training=trained.summary)
    return str(npz), trained.summary
