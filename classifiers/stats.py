"""Paired tests between two configurations scored on the same cross-validation folds.

The paper compares its top models with the plain paired t-test over the 10 folds. The folds
of a k-fold split share most of their training data, so their scores are correlated and the
plain test's variance is too small: it finds differences too often. Nadeau and Bengio's
corrected resampled t-test ("Inference for the generalization error", Machine Learning 52,
2003) widens the variance from ``s²/k`` to ``s² (1/k + n_test/n_train)``. Both are reported.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats


@dataclass(frozen=True)
class PairedTest:
    """Result of a two-sided paired test on per-fold score differences (a - b).

    :param mean_difference: mean of the per-fold differences.
    :param t: the t statistic; with no variance (every difference the same), 0 when they are
        all 0 and ``nan`` when they are one non-zero shift.
    :param p: the two-sided p-value; with no variance, 1 when all differences are 0 and
        ``nan`` for a non-zero shift.
    :param dof: degrees of freedom, k - 1.
    """

    mean_difference: float
    t: float
    p: float
    dof: int


def _differences(a: Sequence[float], b: Sequence[float]) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError(
            f"paired scores must be two 1-D sequences of one length, got {a.shape} and {b.shape}"
        )
    if len(a) < 2:
        raise ValueError(f"a paired test needs at least 2 folds, got {len(a)}")
    return a - b


def paired_ttest(a: Sequence[float], b: Sequence[float]) -> PairedTest:
    """The plain paired t-test the paper used (:func:`scipy.stats.ttest_rel`).

    :param a: per-fold scores of the first configuration.
    :param b: per-fold scores of the second, on the same folds in the same order.
    """
    d = _differences(a, b)
    if np.allclose(d, d[0]):
        return _degenerate(d)
    res = stats.ttest_rel(np.asarray(a, float), np.asarray(b, float))
    return PairedTest(float(d.mean()), float(res.statistic), float(res.pvalue), len(d) - 1)


def corrected_ttest(
    a: Sequence[float], b: Sequence[float], n_train: int, n_test: int
) -> PairedTest:
    """Nadeau–Bengio corrected resampled t-test.

    ``t = mean(d) / sqrt((1/k + n_test/n_train) * var(d, ddof=1))`` with k - 1 degrees of
    freedom, where ``d`` are the per-fold differences.

    :param a: per-fold scores of the first configuration.
    :param b: per-fold scores of the second, on the same folds in the same order.
    :param n_train: training samples per fold (before any resampling).
    :param n_test: validation samples per fold.
    """
    d = _differences(a, b)
    if n_train <= 0 or n_test <= 0:
        raise ValueError(f"n_train and n_test must be positive, got {n_train} and {n_test}")
    if np.allclose(d, d[0]):
        return _degenerate(d)
    k = len(d)
    t = float(d.mean() / np.sqrt((1.0 / k + n_test / n_train) * d.var(ddof=1)))
    p = float(2.0 * stats.t.sf(abs(t), df=k - 1))
    return PairedTest(float(d.mean()), t, p, k - 1)


def _degenerate(d: np.ndarray) -> PairedTest:
    # constant differences: no variance to test against; equal scores are "no difference"
    # (p = 1), a constant non-zero shift has no defined t either and is reported as nan
    mean = float(d.mean())
    if np.isclose(mean, 0.0):
        return PairedTest(0.0, 0.0, 1.0, len(d) - 1)
    return PairedTest(mean, float("nan"), float("nan"), len(d) - 1)
