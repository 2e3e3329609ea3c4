"""Model files with a class-probability calibrator: round trip, rejection of bad calibration
fields (the message names the file, the calibration entry and the field), files without one."""
import json

import numpy as np
import pytest

from tactile_classify.core.calibration import (
    PairwiseCouplingCalibrator,
    SoftmaxCalibrator,
    pair_scores,
)
from tactile_classify.core.dagsvm import DAGSVM
from tactile_classify.core.features import FeatureSpec, make_features
from tactile_classify.core.model_io import load_model, save_model
from tactile_common.core.errors import InvalidFileError
from tactile_cs.core.sbhe import make_operator
from tactile_sim.core.objects import CLASS_NAMES

pytestmark = pytest.mark.pure


@pytest.fixture(scope='module')
def fitted(synth_small):
    spec = FeatureSpec.compressed(make_operator('sbhe', 4096, 16, 32, 0).spec)
    X = make_features(synth_small, spec)
    y = synth_small.labels
    half = np.arange(len(y)) % 2 == 0
    model = DAGSVM(C=1.0).fit(X[half], y[half])
    S = pair_scores(model, X[~half])
    coupling = PairwiseCouplingCalibrator(classes=model.classes_).fit(S, y[~half])
    softmax = SoftmaxCalibrator(classes=model.classes_).fit(S, y[~half])
    return model, spec, X, {'pairwise_coupling': coupling, 'softmax': softmax}


@pytest.fixture
def saved(fitted, tmp_path):
    model, spec, _, calibrators = fitted
    save_model(model, spec, tmp_path / 'm', class_names=CLASS_NAMES,
               calibrator=calibrators['pairwise_coupling'])
    return tmp_path / 'm'


def _edit_calibration(stem, edit):
    js = stem.with_suffix('.json')
    meta = json.loads(js.read_text())
    edit(meta['calibration'])
    js.write_text(json.dumps(meta))


@pytest.mark.parametrize('method', ['pairwise_coupling', 'softmax'])
def test_calibrated_model_loads_with_identical_probabilities(fitted, tmp_path, method):
    model, spec, X, calibrators = fitted
    save_model(model, spec, tmp_path / 'm', class_names=CLASS_NAMES, calibrator=calibrators[method])
    loaded, _ = load_model(tmp_path / 'm')
    assert type(loaded.calibrator_) is type(calibrators[method])
    np.testing.assert_array_equal(loaded.calibrator_.classes_, model.classes_)
    S = pair_scores(loaded, X)
    proba = loaded.calibrator_.predict_proba(S)
    np.testing.assert_array_equal(proba, calibrators[method].predict_proba(pair_scores(model, X)))
    np.testing.assert_allclose(proba.sum(axis=1), 1.0, atol=1e-9)
    assert json.loads((tmp_path / 'm.json').read_text())['calibration']['method'] == method


def test_model_without_calibration_loads_with_no_calibrator(fitted, tmp_path):
    model, spec, X, _ = fitted
    save_model(model, spec, tmp_path / 'old', class_names=CLASS_NAMES)
    assert 'calibration' not in json.loads((tmp_path / 'old.json').read_text())
    loaded, _ = load_model(tmp_path / 'old')
    assert loaded.calibrator_ is None
    np.testing.assert_array_equal(loaded.predict(X), model.predict(X))


def test_saving_a_calibrator_of_other_classes_is_refused(fitted, tmp_path, synth_small):
    model, spec, X, _ = fitted
    keep = synth_small.labels < 3
    other = DAGSVM(C=1.0).fit(X[keep], synth_small.labels[keep])
    cal = PairwiseCouplingCalibrator(classes=other.classes_).fit(pair_scores(other, X[keep]),
                                                                 synth_small.labels[keep])
    with pytest.raises(ValueError, match='calibrator classes .* are not the model classes'):
        save_model(model, spec, tmp_path / 'x', class_names=CLASS_NAMES, calibrator=cal)


def _set(field, value):
    return lambda c: c.__setitem__(field, value)


def _drop(field):
    return lambda c: c.pop(field)


@pytest.mark.parametrize('edit, match', [
    (_set('method', 'platt'), r'calibration.*method'),
    (_set('A', [0.5, 'x']), r'calibration.*\bA\b'),
    (_set('A', [0.5, 1.0]), r'calibration A has 2 entries; 16 classes need one per pair, 120'),
    (_set('n_fit', [3]), r'calibration n_fit has 1 entries'),
    (_set('min_prob', 0.7), r'calibration min_prob must lie in \(0, 0.5\)'),
    (_set('beta', -1.0), r'calibration.*beta.*positive'),
    (_drop('B'), r"calibration.*missing field\(s\) \['B'\]"),
    (_set('temperature', 2.0), r"calibration.*unknown field\(s\) \['temperature'\]"),
    (_set('extra', 1), r'calibration.*extra'),
], ids=['method', 'A_not_numbers', 'A_size', 'n_fit_size', 'min_prob', 'beta', 'missing_B',
        'field_of_another_method', 'unknown_field'])
def test_bad_calibration_fields_are_rejected_naming_file_entry_and_field(saved, edit, match):
    _edit_calibration(saved, edit)
    with pytest.raises(InvalidFileError, match=match) as info:
        load_model(saved)
    assert info.value.path.endswith('m.json')
    assert str(info.value).startswith(info.value.path + ': ')


def test_calibration_that_is_not_a_mapping_is_rejected_naming_the_file(saved):
    js = saved.with_suffix('.json')
    meta = json.loads(js.read_text())
    meta['calibration'] = 5
    js.write_text(json.dumps(meta))
    with pytest.raises(InvalidFileError, match=r'm\.json: calibration must be a mapping'):
        load_model(saved)
