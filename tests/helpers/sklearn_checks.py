"""scikit-learn's estimator checks as pytest parameters with expected failures, on each supported
scikit-learn: 1.6 and later take ``expected_failed_checks``; 1.4 (Ubuntu 24.04's) has no such
argument, so its checks are listed with ``check_estimator(generate_only=True)`` and marked here."""

from __future__ import annotations

import pytest
from sklearn.utils import estimator_checks

from tactile_classify.core.sklearn_compat import has_tags_api


def parametrize_with_checks(estimators, expected_failed_checks: dict):
    """``@pytest.mark.parametrize('estimator, check', ...)`` over every check of every estimator;
    ``expected_failed_checks`` maps a check's name to why it fails (an xfail, strict on 1.4)."""
    if has_tags_api():
        return estimator_checks.parametrize_with_checks(
            estimators, expected_failed_checks=lambda est: expected_failed_checks)
    params = []
    for estimator in estimators:
        for est, check in estimator_checks.check_estimator(estimator, generate_only=True):
            name = getattr(check, 'func', check).__name__
            marks = ([pytest.mark.xfail(reason=expected_failed_checks[name], strict=True)]
                     if name in expected_failed_checks else [])
            params.append(pytest.param(est, check, marks=marks))
    return pytest.mark.parametrize('estimator, check', params,
                                   ids=estimator_checks._get_check_estimator_ids)
