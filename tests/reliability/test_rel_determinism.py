"""Reliability: the same seeds give byte-identical artefacts across two runs.

Datasets (bag bytes), SBHE specs, measurements, trained models (npz/json bytes) and experiment
results are produced twice in this process (the second dataset with another worker count) and
compared byte for byte; a different seed must change them (so the comparison can fail).
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from tactile_classify.core.dagsvm import DAGSVM
from tactile_classify.core.features import FeatureSpec, make_features
from tactile_classify.core.model_io import save_model
from tactile_cs.core.sbhe import KINDS, make_operator
from tactile_cs.core.spec import save_spec
from tactile_sim.core.dataset import generate_dataset
from tactile_sim.io.dataset_bag import write_dataset_bag

pytestmark = pytest.mark.pure

OBJECTS = ('banana', 'cup', 'tuna_can')
PERTS = np.arange(0, 360, 20)   # 18 poses per object


def digest_dir(path) -> dict:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(path.iterdir())}


def _dataset(seed, workers):
    return generate_dataset(OBJECTS, resolutions=(64, 16, 4), perturbations=PERTS, seed=seed,
                            workers=workers, progress=False)


@pytest.fixture(scope='module')
def datasets():
    return _dataset(3, 1), _dataset(3, 2), _dataset(4, 1)


def test_dataset_bags_are_byte_identical(datasets, tmp_path):
    a, b, other = datasets
    # same bag name in three directories (the storage file and metadata.yaml carry the name)
    da = digest_dir(write_dataset_bag(a, tmp_path / 'a' / 'bag'))
    db = digest_dir(write_dataset_bag(b, tmp_path / 'b' / 'bag'))
    do = digest_dir(write_dataset_bag(other, tmp_path / 'o' / 'bag'))
    assert set(da) == {'bag.mcap', 'metadata.yaml'}
    assert da == db
    assert da['bag.mcap'] != do['bag.mcap'], 'another noise seed must change the bag'


@pytest.mark.parametrize('kind', KINDS)
def test_specs_and_measurements_are_byte_identical(kind, tmp_path):
    n, m = 1024, 32
    block = 32 if kind.startswith('sbhe') else n
    ops = [make_operator(kind, n=n, m=m, block_size=block, seed=9) for _ in range(2)]
    save_spec(ops[0].spec, tmp_path / 'a.json')
    save_spec(ops[1].spec, tmp_path / 'b.json')
    assert (tmp_path / 'a.json').read_bytes() == (tmp_path / 'b.json').read_bytes()
    x = np.random.default_rng(0).random((3, n))
    assert ops[0].apply(x).tobytes() == ops[1].apply(x).tobytes()
    other = make_operator(kind, n=n, m=m, block_size=block, seed=10)
    assert other.spec.checksum != ops[0].spec.checksum


def _train_and_save(ds, stem, phi_seed=0):
    op = make_operator('sbhe', n=4096, m=16, block_size=32, seed=phi_seed)
    spec = FeatureSpec.compressed(op.spec)
    X = make_features(ds, spec, op)
    model = DAGSVM(C=0.5).fit(X, ds.labels)
    npz, js = save_model(model, spec, stem, class_names=ds.class_names, training={'seed': 3})
    return npz.read_bytes(), js.read_bytes(), model.predict(X)


def test_models_and_predictions_are_byte_identical(datasets, tmp_path):
    a, b, _ = datasets
    npz_a, js_a, pred_a = _train_and_save(a, tmp_path / 'a')
    npz_b, js_b, pred_b = _train_and_save(b, tmp_path / 'b')
    assert npz_a == npz_b
    assert js_a == js_b
    assert pred_a.tobytes() == pred_b.tobytes()
    npz_c, _, _ = _train_and_save(a, tmp_path / 'c', phi_seed=1)
    assert npz_c != npz_a


def test_experiment_results_are_identical(datasets):
    """The same numbers from the datasets simulated with 1 and with 2 workers (the executors of
    reproduce itself are compared in tests/classify/test_classify_reproduce_dask.py)."""
    from tactile_experiments.reproduce import computed_results, quick_config, run
    from tactile_experiments.sweep import canonical_json
    a, b, _ = datasets
    cfg = dict(signal_sizes=(4096, 16), training_features=('sbhe:16',), confusion=('sbhe:16', 9),
               extra_features=(), method_features=(), methods=('ovo',), training_sizes=(60, 9))
    s1 = canonical_json(computed_results(run(a, quick_config(**cfg), progress=False)))
    s2 = canonical_json(computed_results(run(b, quick_config(**cfg), progress=False)))
    assert s1 == s2
    assert len(s1) > 200
