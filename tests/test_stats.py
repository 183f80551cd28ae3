"""Paired tests against values worked out by hand."""

from __future__ import annotations

import math

import pytest
from scipy import stats

from classifiers.stats import corrected_ttest, paired_ttest

A = [0.80, 0.90, 0.70, 0.85]
B = [0.75, 0.80, 0.72, 0.80]
# d = [0.05, 0.10, -0.02, 0.05]: mean 0.045, sample variance 0.0073 / 3


def test_plain_paired_ttest_by_hand():
    var = 0.0073 / 3
    t = 0.045 / math.sqrt(var / 4)
    res = paired_ttest(A, B)
    assert res.mean_difference == pytest.approx(0.045)
    assert res.t == pytest.approx(t)
    assert t == pytest.approx(1.8245, abs=1e-4)
    assert res.p == pytest.approx(2 * stats.t.sf(t, 3))
    assert res.dof == 3


def test_corrected_ttest_by_hand():
    var = 0.0073 / 3
    t = 0.045 / math.sqrt((1 / 4 + 10 / 90) * var)  # 10 validation, 90 training samples
    res = corrected_ttest(A, B, n_train=90, n_test=10)
    assert res.t == pytest.approx(t)
    assert t == pytest.approx(1.5181, abs=1e-4)
    assert res.p == pytest.approx(2 * stats.t.sf(t, 3))
    assert res.p > paired_ttest(A, B).p  # the correction only widens the variance


def test_sign_follows_the_order():
    assert corrected_ttest(B, A, 90, 10).t == pytest.approx(-corrected_ttest(A, B, 90, 10).t)


def test_equal_scores_are_no_difference():
    res = paired_ttest([0.5, 0.6, 0.7], [0.5, 0.6, 0.7])
    assert (res.t, res.p) == (0.0, 1.0)
    shifted = corrected_ttest([0.6, 0.7], [0.5, 0.6], 9, 1)
    assert shifted.mean_difference == pytest.approx(0.1) and math.isnan(shifted.p)


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="one length"):
        paired_ttest([0.1, 0.2], [0.1])
    with pytest.raises(ValueError, match="at least 2 folds"):
        paired_ttest([0.1], [0.2])
    with pytest.raises(ValueError, match="positive"):
        corrected_ttest(A, B, 0, 10)
