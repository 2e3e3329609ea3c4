"""scikit-learn's estimator API across the versions we support (1.4.1, Ubuntu 24.04's, and newer).

scikit-learn 1.6 replaced the private ``BaseEstimator._validate_data`` and ``_more_tags`` with the
public ``sklearn.utils.validation.validate_data`` and ``__sklearn_tags__`` (``sklearn.utils.Tags``).
ROS 2 Jazzy's platform, Ubuntu 24.04, ships scikit-learn 1.4.1. This module is the one place that
tells the two apart; ``DAGSVM`` calls ``validate_data`` and the tag functions here. Nothing is
imported at module level (the classifier node imports DAGSVM, and scikit-learn costs ~1-2 s).
"""

from __future__ import annotations

import functools


@functools.lru_cache(maxsize=1)
def has_tags_api() -> bool:
    """True where scikit-learn has ``validate_data`` and ``Tags`` (>= 1.6), False before."""
    import sklearn.utils.validation
    return hasattr(sklearn.utils.validation, 'validate_data')


def validate_data(estimator, X, y='no_validation', *, reset=True, **check_params):
    """``sklearn.utils.validation.validate_data`` on every supported scikit-learn.

    Checks X (and y, unless ``'no_validation'``) with ``check_array`` / ``check_X_y`` and
    ``check_params`` (e.g. ``dtype``), and sets (``reset=True``, in ``fit``) or checks (``False``)
    ``n_features_in_`` and ``feature_names_in_`` on ``estimator``.

    Returns:
        the validated X, or (X, y) when y was given.
    """
    if has_tags_api():
        from sklearn.utils.validation import validate_data as sklearn_validate_data
        return sklearn_validate_data(estimator, X, y, reset=reset, **check_params)
    # < 1.6: the body of BaseEstimator._validate_data. Its feature-name and feature-count helpers
    # read and set only the estimator's attributes, so they serve one that is no BaseEstimator.
    from sklearn.base import BaseEstimator
    from sklearn.utils.validation import check_array, check_X_y

    BaseEstimator._check_feature_names(estimator, X, reset=reset)
    check_params = {'estimator': estimator, **check_params}
    if isinstance(y, str) and y == 'no_validation':
        X = check_array(X, input_name='X', **check_params)
        out = X
    else:
        X, y = check_X_y(X, y, **check_params)
        out = X, y
    BaseEstimator._check_n_features(estimator, X, reset=reset)
    return out


def classifier_tags():
    """``__sklearn_tags__`` of a classifier that needs y (scikit-learn >= 1.6)."""
    from sklearn.utils import ClassifierTags, Tags, TargetTags
    return Tags(estimator_type='classifier', target_tags=TargetTags(required=True),
                classifier_tags=ClassifierTags())


def classifier_more_tags() -> dict:
    """The same as ``_more_tags`` (scikit-learn < 1.6; ignored by 1.6 and later, which read
    ``__sklearn_tags__`` when a class defines both)."""
    return {'requires_y': True}
