"""Model save/load: round trip, identical bytes, and rejection of corrupt / tampered / wrong
files."""
import hashlib
import io
import json
import zipfile

import numpy as np
import pytest

from tactile_classify.core.dagsvm import DAGSVM
from tactile_classify.core.features import FeatureSpec, make_features
from tactile_classify.core.model_io import load_model, save_model
from tactile_common.core.errors import InvalidFileError
from tactile_cs.core.sbhe import make_operator
from tactile_sim.core.objects import CLASS_NAMES

pytestmark = pytest.mark.pure


@pytest.fixture(scope='module')
def trained(synth_small):
    spec = FeatureSpec.compressed(make_operator('sbhe', 4096, 16, 32, 0).spec)
    X = make_features(synth_small, spec)
    model = DAGSVM(C=1.0).fit(X, synth_small.labels)
    return model, spec, X


@pytest.fixture
def saved(trained, tmp_path):
    model, spec, _ = trained
    save_model(model, spec, tmp_path / 'm', class_names=CLASS_NAMES, training={'note': 'test'})
    return tmp_path / 'm'


def _rewrite_npz(stem, **replace):
    """Rewrite arrays in the npz and fix up the json sha so only the content check can fail."""
    npz = stem.with_suffix('.npz')
    with np.load(npz, allow_pickle=False) as f:
        arrays = {k: f[k] for k in f.files}
    arrays.update(replace)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    npz.write_bytes(buf.getvalue())
    meta = json.loads(stem.with_suffix('.json').read_text())
    meta['npz_sha256'] = hashlib.sha256(buf.getvalue()).hexdigest()
    stem.with_suffix('.json').write_text(json.dumps(meta))


def test_round_trip_identical_predictions(trained, saved):
    model, spec, X = trained
    loaded, lspec = load_model(saved)
    assert lspec == spec
    assert np.array_equal(loaded.predict(X), model.predict(X))
    np.testing.assert_array_equal(loaded.decision_function(X), model.decision_function(X))
    assert loaded.class_names_ == CLASS_NAMES and loaded.training_ == {'note': 'test'}
    for path in (saved.with_suffix('.npz'), saved.with_suffix('.json')):
        assert load_model(path)[1] == spec


def test_same_model_same_bytes(trained, tmp_path):
    model, spec, _ = trained
    a = save_model(model, spec, tmp_path / 'a')
    b = save_model(model, spec, tmp_path / 'b')
    assert a[0].read_bytes() == b[0].read_bytes()


def test_corrupt_npz_rejected(saved):
    npz = saved.with_suffix('.npz')
    data = bytearray(npz.read_bytes())
    data[len(data) // 2] ^= 0xFF
    npz.write_bytes(bytes(data))
    with pytest.raises(InvalidFileError, match=r'm\.npz: sha256 mismatch'):
        load_model(saved)


def test_truncated_files_rejected(saved):
    js = saved.with_suffix('.json')
    js.write_text(js.read_text()[:50])
    with pytest.raises(InvalidFileError, match=r'm\.json: not valid UTF-8 JSON'):
        load_model(saved)


def test_truncated_npz_with_matching_sha_rejected(saved):
    npz = saved.with_suffix('.npz')
    data = npz.read_bytes()[:200]
    npz.write_bytes(data)
    meta = json.loads(saved.with_suffix('.json').read_text())
    meta['npz_sha256'] = hashlib.sha256(data).hexdigest()
    saved.with_suffix('.json').write_text(json.dumps(meta))
    with pytest.raises(InvalidFileError, match='not a valid npz archive'):
        load_model(saved)


def test_missing_file(tmp_path):
    with pytest.raises(InvalidFileError, match='cannot read'):
        load_model(tmp_path / 'nothing')


@pytest.mark.parametrize('field, value, match', [
    ('format_version', 99, 'unsupported format_version'),
    ('format', 'other', 'not a DAGSVM model'),
    ('C', -1, 'C must be'),
    ('class_names', ['a'], 'class_names'),
])
def test_tampered_json_rejected(saved, field, value, match):
    js = saved.with_suffix('.json')
    meta = json.loads(js.read_text())
    meta[field] = value
    js.write_text(json.dumps(meta))
    with pytest.raises(InvalidFileError, match=match):
        load_model(saved)


def test_wrong_feature_spec_rejected(saved):
    js = saved.with_suffix('.json')
    meta = json.loads(js.read_text())
    meta['feature_spec']['measurement']['seed'] = 5      # checksum no longer matches the seed
    js.write_text(json.dumps(meta))
    with pytest.raises(InvalidFileError, match='bad feature spec.*checksum'):
        load_model(saved)
    meta['feature_spec'] = FeatureSpec('raw', 8).to_dict()   # dim 64 != the arrays' 16
    js.write_text(json.dumps(meta))
    with pytest.raises(InvalidFileError,
                       match=r"array 'coef' has shape \(120, 16\), expected \(120, 64\)"):
        load_model(saved)


@pytest.mark.parametrize('replace, match', [
    (dict(coef=np.zeros((120, 15))), "'coef' has shape"),
    (dict(intercept=np.full(120, np.nan)), 'NaN or infinite'),
    (dict(classes=np.arange(16, dtype=np.int32)), 'dtype int32'),
    (dict(pairs=np.zeros((120, 2), dtype=np.int64)), 'pair order'),
    (dict(scale=np.zeros(16)), 'scale must be positive'),
    (dict(extra=np.zeros(1)), 'archive members'),
    (dict(classes=np.array([3, 1] + list(range(4, 18)), dtype=np.int64)), 'strictly increasing'),
])
def test_bad_arrays_rejected(saved, replace, match):
    _rewrite_npz(saved, **replace)
    with pytest.raises(InvalidFileError, match=match):
        load_model(saved)


def test_object_arrays_never_unpickled(saved):
    npz = saved.with_suffix('.npz')
    buf = io.BytesIO()
    with zipfile.ZipFile(npz) as src, zipfile.ZipFile(buf, 'w') as dst:
        for info in src.infolist():
            if info.filename == 'mean.npy':
                member = io.BytesIO()
                # an object-dtype header: loading it would need unpickling the payload
                np.lib.format.write_array_header_1_0(
                    member, {'descr': '|O', 'fortran_order': False, 'shape': (16,)})
                member.write(b'\x80\x04not-a-real-pickle')
                dst.writestr('mean.npy', member.getvalue())
            else:
                dst.writestr(info, src.read(info))
    npz.write_bytes(buf.getvalue())
    meta = json.loads(saved.with_suffix('.json').read_text())
    meta['npz_sha256'] = hashlib.sha256(buf.getvalue()).hexdigest()
    saved.with_suffix('.json').write_text(json.dumps(meta))
    with pytest.raises(InvalidFileError, match='cannot read arrays'):
        load_model(saved)


def test_absurd_sizes_refused_before_reading(saved, monkeypatch):
    import tactile_classify.core.model_io as mio
    monkeypatch.setattr(mio, 'MAX_NPZ_BYTES', 1000)
    with pytest.raises(InvalidFileError, match='larger than the 1000-byte limit'):
        load_model(saved)


def test_save_validation(trained, tmp_path):
    model, spec, _ = trained
    with pytest.raises(ValueError, match='has dim 64'):
        save_model(model, FeatureSpec('raw', 8), tmp_path / 'x')
    with pytest.raises(ValueError, match='not fitted'):
        save_model(DAGSVM(), spec, tmp_path / 'x')
    with pytest.raises(ValueError, match='do not cover'):
        save_model(model, spec, tmp_path / 'x', class_names=['a', 'b'])


def test_loaded_model_refuses_other_phi(saved):
    _, spec = load_model(saved)
    other = make_operator('sbhe', 4096, 16, 32, 1).spec
    with pytest.raises(ValueError, match=f'{spec.measurement.fingerprint}.*{other.fingerprint}'):
        spec.require_compatible(other)


def test_standardised_model_round_trip_uses_folded_weights(synth_small, tmp_path):
    """Format version 1 files carry mean/scale (the former default standardised): loading folds
    them into the cached weights once, and predictions equal the fitted model's."""
    spec = FeatureSpec.compressed(make_operator('sbhe', 4096, 16, 32, 0).spec)
    X = make_features(synth_small, spec)
    model = DAGSVM(C=1.0, standardize=True, max_iter=20_000).fit(X, synth_small.labels)
    save_model(model, spec, tmp_path / 's')
    loaded, _ = load_model(tmp_path / 's')
    assert loaded.standardize is True and np.any(loaded.scale_ != 1.0)
    assert np.array_equal(loaded.predict(X), model.predict(X))
    np.testing.assert_allclose(loaded._W, model.coef_ / model.scale_)
    assert [loaded.predict(X[k:k + 1])[0] for k in range(0, len(X),
                                                         37)] == model.predict(X[::37]).tolist()
