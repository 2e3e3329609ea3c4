"""The scikit-learn compatibility layer: validation and tags of DAGSVM on the installed version
(the dev venv has the newest, .venv-floor Ubuntu 24.04's 1.4.1: `scripts/test.sh --floor`)."""
import numpy as np
import pytest
import sklearn
from sklearn.base import is_classifier

from tactile_classify.core import sklearn_compat
from tactile_classify.core.dagsvm import DAGSVM

pytestmark = pytest.mark.pure


def _version(text):
    return tuple(int(part) for part in text.split('.')[:2])


def test_tags_api_detected_where_scikit_learn_introduced_it():
    assert sklearn_compat.has_tags_api() == (_version(sklearn.__version__) >= (1, 6))


def test_validate_data_sets_feature_count_and_returns_float64():
    X = np.arange(12, dtype=np.int32).reshape(4, 3)
    y = np.array([0, 1, 0, 1])
    est = DAGSVM()
    X_out, y_out = sklearn_compat.validate_data(est, X, y, dtype=np.float64)
    assert X_out.dtype == np.float64 and np.array_equal(X_out, X)
    assert np.array_equal(y_out, y)
    assert est.n_features_in_ == 3
    assert not hasattr(est, 'feature_names_in_')


def test_validate_data_checks_feature_count_without_reset():
    est = DAGSVM()
    sklearn_compat.validate_data(est, np.zeros((4, 3)), np.array([0, 1, 0, 1]))
    X = sklearn_compat.validate_data(est, np.ones((2, 3)), reset=False, dtype=np.float64)
    assert X.shape == (2, 3)
    with pytest.raises(ValueError, match='X has 2 features, but DAGSVM is expecting 3 features'):
        sklearn_compat.validate_data(est, np.ones((2, 2)), reset=False)
    assert est.n_features_in_ == 3


def test_validate_data_rejects_bad_input_like_scikit_learn():
    est = DAGSVM()
    with pytest.raises(ValueError, match='NaN'):
        sklearn_compat.validate_data(est, np.array([[np.nan, 1.0]]), np.array([0]))
    with pytest.raises(ValueError, match='inconsistent numbers of samples'):
        sklearn_compat.validate_data(est, np.zeros((3, 2)), np.array([0, 1]))
    with pytest.raises(ValueError, match='requires y to be passed'):
        sklearn_compat.validate_data(est, np.zeros((3, 2)), None)


def test_dagsvm_is_a_classifier_that_requires_y():
    est = DAGSVM()
    assert is_classifier(est)
    if sklearn_compat.has_tags_api():
        from sklearn.utils import get_tags
        tags = get_tags(est)
        assert tags.estimator_type == 'classifier' and tags.target_tags.required
    else:
        from sklearn.utils._tags import _safe_tags
        assert _safe_tags(est, key='requires_y') is True


def test_dagsvm_fits_and_predicts_through_the_layer():
    rng = np.random.default_rng(0)
    X = np.concatenate([rng.normal(-2, 0.3, (20, 2)), rng.normal(2, 0.3, (20, 2))])
    y = np.repeat(['a', 'b'], 20)
    model = DAGSVM(C=1.0).fit(X, y)
    assert model.n_features_in_ == 2
    assert model.score(X, y) == 1.0
    with pytest.raises(ValueError, match='X has 3 features, but DAGSVM is expecting 2 features'):
        model.predict(np.zeros((1, 3)))
