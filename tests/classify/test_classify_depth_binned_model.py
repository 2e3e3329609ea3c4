"""The model file of a DepthBinnedClassifier (model_io.save_depth_binned_model /
load_depth_binned_model): npz + json, schema-validated, no pickle; DAGSVM files load as before."""

import hashlib
import json

import numpy as np
import pytest

from tactile_classify.core.features import FeatureSpec
from tactile_classify.core.model_io import (
    _npz_bytes,
    load_any_model,
    load_depth_binned_model,
    load_model,
    save_depth_binned_model,
    save_model,
)
from tactile_classify.core.partial import DepthBinnedClassifier
from tactile_common.core.errors import InvalidFileError
from tactile_cs.core.sbhe import make_operator

from helpers.catalogues import THREE_CLASSES

pytestmark = pytest.mark.pure

EDGES = (0.0, 0.004, 0.010)
NAMES = ('a', 'b', 'c', 'd', 'e')


def frames(n_per_class=30, seed=0, M=4, d=8):
    """Class c shows on feature c in shallow frames and on c + M in deep ones (as
    test_classify_partial); classes 1..4 of five names, so the file maps indices to names."""
    rng = np.random.default_rng(seed)
    y = np.repeat(np.arange(M), 2 * n_per_class)
    depth = np.tile(np.r_[np.full(n_per_class, 0.002), np.full(n_per_class, 0.008)], M)
    X = rng.normal(0, 0.5, (len(y), d))
    X[np.arange(len(y)), np.where(depth > 0.004, y + M, y)] += 2.0
    return X, y + 1, depth


@pytest.fixture(scope='module')
def fitted():
    X, y, d = frames(seed=0)
    Xv, yv, dv = frames(seed=1)
    return DepthBinnedClassifier(edges=EDGES, C_step_log2=4).fit(X, y, d, Xv, yv, dv)


@pytest.fixture(scope='module')
def spec():
    return FeatureSpec.compressed(make_operator('sbhe', 4096, 8, 32, 0).spec)


@pytest.fixture
def saved(fitted, spec, tmp_path):
    save_depth_binned_model(fitted, spec, tmp_path / 'binned', class_names=NAMES,
                            training={'note': 'test'})
    return tmp_path / 'binned.json'


def test_round_trip_gives_identical_labels_and_probabilities(fitted, spec, saved):
    model, got_spec = load_depth_binned_model(saved)
    assert got_spec == spec and model.class_names_ == NAMES and model.training_ == {'note': 'test'}
    np.testing.assert_array_equal(model.classes_, fitted.classes_)
    np.testing.assert_array_equal(model._edges(), fitted._edges())
    X, _, d = frames(seed=2)
    want_labels, want_p = fitted.predict_with_proba(X, d)
    labels, p = model.predict_with_proba(X, d)
    np.testing.assert_array_equal(labels, want_labels)
    np.testing.assert_array_equal(p, want_p)   # floats round-trip exactly through npz and JSON
    assert type(load_any_model(saved.with_suffix('.npz'))[0]) is DepthBinnedClassifier


def test_same_model_same_bytes(fitted, spec, saved, tmp_path):
    save_depth_binned_model(fitted, spec, tmp_path / 'again', class_names=NAMES,
                            training={'note': 'test'})
    assert (tmp_path / 'again.npz').read_bytes() == saved.with_suffix('.npz').read_bytes()
    assert (tmp_path / 'again.json').read_bytes() == saved.read_bytes()


def test_dagsvm_files_load_unchanged_and_refuse_a_depth_binned_file(fitted, spec, saved,
                                                                    tmp_path):
    save_model(fitted.models_[0], spec, tmp_path / 'dag', class_names=NAMES)
    dag, _ = load_any_model(tmp_path / 'dag.json')
    assert type(dag).__name__ == 'DAGSVM' and dag.calibrator_ is None
    np.testing.assert_array_equal(dag.coef_, fitted.models_[0].coef_)
    with pytest.raises(InvalidFileError, match='not a DAGSVM model'):
        load_model(saved)
    with pytest.raises(InvalidFileError, match='not a depth-binned model'):
        load_depth_binned_model(tmp_path / 'dag.json')


def _edit(saved, edit):
    meta = json.loads(saved.read_text())
    edit(meta)
    saved.write_text(json.dumps(meta))


@pytest.mark.parametrize('edit, match', [
    (lambda m: m.__setitem__('edges_m', [0.0, 0.01, 0.004]), r'edges_m must be strictly incr'),
    (lambda m: m.__setitem__('edges_m', [0.0, 0.002, 0.004, 0.01]),
     r'bins has 2 entries but edges_m has 4 edges'),
    (lambda m: m.__setitem__('absent_proba', 1.5), r'absent_proba must lie in \(0, 1\)'),
    (lambda m: m['bins'][1].__setitem__('C', -1.0), r'bins\[1\]\.C must be a positive'),
    (lambda m: m['bins'][0].__setitem__('classes', [3, 2]), r'bins\[0\]\.classes must be strict'),
    (lambda m: m['bins'][0].__setitem__('classes', [1, 2, 3, 7]),
     r'bins\[0\]\.classes \[1, 2, 3, 7\] are not all among classes'),
    (lambda m: m['bins'][1].pop('calibration'), r"bins\[1\]: missing field\(s\) \['calibration'"),
    (lambda m: m['bins'][1].__setitem__('weights', []), r"bins\[1\]: unknown field\(s\)"),
    (lambda m: m['bins'][0]['calibration'].__setitem__('A', [0.5]),
     r'bins\[0\]: calibration A has 1 entries; 4 classes need one per pair, 6'),
    (lambda m: m.__setitem__('class_names', ['a', 'b']), r'2 class names do not cover class'),
    (lambda m: m.pop('feature_spec'), r"missing field\(s\) \['feature_spec'\]"),
    (lambda m: m.__setitem__('format_version', 2), r'unsupported format_version 2'),
], ids=['edges_order', 'bins_vs_edges', 'absent_proba', 'bin_C', 'bin_classes_order',
        'bin_classes_foreign', 'bin_missing_calibration', 'bin_unknown_field',
        'bin_calibration_size', 'class_names', 'missing_spec', 'version'])
def test_bad_fields_are_rejected_naming_file_entry_and_field(saved, edit, match):
    _edit(saved, edit)   # the npz is untouched: its sha256 still matches
    with pytest.raises(InvalidFileError, match=match) as info:
        load_depth_binned_model(saved)
    assert str(info.value).startswith(str(saved) + ': ')


def test_arrays_of_the_wrong_shape_or_members_are_rejected_naming_the_npz(saved):
    npz = saved.with_suffix('.npz')
    with np.load(npz) as f:
        arrays = {k: f[k] for k in f.files}
    for name, change, match in (
            ('coef', lambda a: a['bin1_coef'][:, :4], r'bin1_coef has shape \(6, 4\), expected '
                                                      r'\(6, 8\) for bin 1'),
            ('member', lambda a: None, r'archive members')):
        a = dict(arrays)
        if name == 'member':
            a.pop('bin0_mean')
        else:
            a['bin1_coef'] = np.ascontiguousarray(change(a))
        data = _npz_bytes(a, {k: np.float64 for k in a})
        npz.write_bytes(data)
        meta = json.loads(saved.read_text())
        meta['npz_sha256'] = hashlib.sha256(data).hexdigest()
        saved.write_text(json.dumps(meta))
        with pytest.raises(InvalidFileError, match=match) as info:
            load_depth_binned_model(saved)
        assert info.value.path == str(npz)


def test_an_edited_npz_is_refused_by_its_sha256(saved):
    npz = saved.with_suffix('.npz')
    data = bytearray(npz.read_bytes())
    data[-40] ^= 1
    npz.write_bytes(bytes(data))
    with pytest.raises(InvalidFileError, match='sha256 mismatch'):
        load_depth_binned_model(saved)


def test_train_depth_binned_on_simulated_presses_saves_a_model_that_loads(tmp_path):
    from tactile_classify.core.training import press_frames_known, train_depth_binned
    from tactile_sim.core.press import PressProfile, generate_press_dataset, press_schedule
    op = make_operator('sbhe', 4096, 16, 32, 0)
    sched = press_schedule(PressProfile(press_s=0.02, hold_s=0.005, release_s=0.005,
                                        approach_s=0.004), 500.0)
    ds = generate_press_dataset(['racquetball', 'cracker_box', 'tuna_can'], sched,
                                perturbations=np.arange(0, 360, 24), seed=1, transform=op.apply,
                                progress=False)
    spec = FeatureSpec.compressed(op.spec)
    trained = train_depth_binned(ds, spec, edges_m=(0.0, 0.004, 0.0099, 0.010), seed=2)
    again = train_depth_binned(ds, spec, edges_m=(0.0, 0.004, 0.0099, 0.010), seed=2)
    np.testing.assert_array_equal(trained.model.models_[1].coef_, again.model.models_[1].coef_)
    s = trained.summary
    assert s['n_dev_presses'] + s['n_val_presses'] + s['n_test_presses'] == len(ds)
    assert 0 < s['evidence_weight'] <= 1
    assert s['test']['frame_accuracy_at_full_depth'] > 0.8   # chance: 1/3
    depth, seen = press_frames_known(sched)
    assert depth[seen].min() > 0 and depth[seen].max() == pytest.approx(0.010)
    save_depth_binned_model(trained.model, spec, tmp_path / 'b', class_names=ds.class_names,
                            training=s)
    model, _ = load_depth_binned_model(tmp_path / 'b')
    X = ds.frames[:, seen][:, -1].astype(np.float64)
    np.testing.assert_array_equal(model.predict(X, np.full(len(X), 0.010)),
                                  trained.model.predict(X, np.full(len(X), 0.010)))
    with pytest.raises(ValueError, match='the press frames have 16 features'):
        train_depth_binned(ds, FeatureSpec.compressed(make_operator('sbhe', 4096, 8, 32, 0).spec))


CATALOGUE = THREE_CLASSES


def test_tactile_train_depth_binned_simulates_presses_and_saves_a_depth_binned_model(
        tmp_path, capsys):
    from tactile_classify.cli import train
    (tmp_path / 'three.yaml').write_text(CATALOGUE)
    rc = train.main(['--depth-binned', '--catalogue', str(tmp_path / 'three.yaml'), '--out',
                     str(tmp_path / 'b'), '--m', '16', '--poses-step', '20',
                     '--press-duration-ms', '40', '--rate', '500'])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert 'train: depth-binned sbhe m=16' in out and '13 bins, 54 presses' in out
    model, spec = load_any_model(tmp_path / 'b.json')
    assert type(model) is DepthBinnedClassifier and spec.dim == 16
    assert model.class_names_ == ('cracker_box', 'racquetball', 'gravy_can')
    assert model.training_['rate_hz'] == 500.0
    assert model.training_['press_profile']['press_s'] == pytest.approx(0.04)


def test_tactile_train_needs_a_dataset_unless_depth_binned(capsys):
    from tactile_classify.cli import train
    with pytest.raises(SystemExit):
        train.main(['--out', 'x'])
    assert '--dataset is required (or --depth-binned)' in capsys.readouterr().err
    with pytest.raises(SystemExit):
        train.main(['--depth-binned', '--out', 'x', '--standardize'])
    assert '--depth-binned trains on ideal compressed features' in capsys.readouterr().err
