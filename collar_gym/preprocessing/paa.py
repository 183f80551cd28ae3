"""Piecewise Aggregate Approximation (PAA) along time, with fractional segment edges."""

from __future__ import annotations

import numpy as np


def paa(x: np.ndarray, n_segments: int) -> np.ndarray:
    """The series averaged over ``n_segments`` equal segments of time.

    Sample ``i`` is read as a constant value on ``[i, i + 1)``; segment ``j`` covers
    ``[j * T / N, (j + 1) * T / N)`` and takes the mean of the series over that span.
    When ``N`` does not divide ``T``, a sample that straddles two segments counts in
    each with the fraction that falls in it (fractional-weight PAA), so the mean of the
    segments equals the mean of the series exactly (to rounding).

    A series shorter than ``N`` (``T < N``) is handled by the same rule: every segment is
    narrower than a sample, so it repeats the sample it falls in (or blends the two it
    straddles). The output still has ``N`` segments and the same mean: an upsampling
    step function, not an error.

    :param x: array of shape (T,) or (T, C), time along axis 0, ``T >= 1``.
    :param n_segments: the number of segments ``N``, at least 1.
    :return: float64 array of shape (N,) or (N, C).
    :raises ValueError: for an empty series or ``N < 1``.
    """
    if n_segments < 1:
        raise ValueError(f"n_segments must be at least 1, got {n_segments}")
    x = np.asarray(x, dtype=np.float64)
    if x.ndim not in (1, 2):
        raise ValueError(f"expected a series of shape (T,) or (T, C), got {x.shape}")
    t = x.shape[0]
    if t == 0:
        raise ValueError("cannot compute the PAA of an empty series")
    # Integral of the step function at the segment edges j*T/N, in exact integer parts:
    # edge = whole + frac, integral = cumsum[whole] + frac * x[whole].
    edges = np.arange(n_segments + 1, dtype=np.int64) * t
    whole, rest = np.divmod(edges, n_segments)
    frac = rest / n_segments
    cum = np.concatenate([np.zeros((1,) + x.shape[1:]), np.cumsum(x, axis=0)], axis=0)
    step = x[np.minimum(whole, t - 1)]  # at the last edge frac is 0, any sample will do
    if x.ndim == 2:
        frac = frac[:, None]
    integral = cum[whole] + frac * step
    return np.diff(integral, axis=0) * (n_segments / t)
