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

    The segments are differences of running sums: a NaN or infinite sample makes its own
    segments and every later one non-finite, never an earlier one.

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
    cum = np.concatenate([np.zeros((1,) + x.shape[1:]), np.cumsum(x, axis=0)], axis=0)
    return paa_segments(cum, x, t, n_segments, 0, n_segments)


def paa_segments(
    cum: np.ndarray, x: np.ndarray, t: int, n_segments: int, first: int, stop: int
) -> np.ndarray:
    """Segments ``first..stop-1`` of the PAA of a ``t``-sample series to ``n_segments``.

    The one computation behind :func:`paa`, also used on a series still arriving
    (:class:`~collar_gym.preprocessing.streaming.StreamingTransform`): segment ``j`` needs
    only the samples before its right edge ``(j + 1) * t / n_segments``, so ``x`` and
    ``cum`` may hold just the samples seen so far.

    :param cum: the running sums ``cum[i] = x[0] + ... + x[i - 1]`` (``cum[0] = 0``), float64,
        at least up to the right edge of segment ``stop - 1``.
    :param x: the samples seen so far, float64 (at least those that straddle an edge).
    :param t: the length of the whole series.
    :param n_segments: the number of segments of the whole series.
    :param first: the first segment wanted.
    :param stop: one past the last segment wanted.
    :return: float64 array (stop - first,) or (stop - first, C).
    """
    # Integral of the step function at the segment edges j*T/N, in exact integer parts:
    # edge = whole + frac, integral = cum[whole] + frac * x[whole].
    edges = np.arange(first, stop + 1, dtype=np.int64) * t
    whole, rest = np.divmod(edges, n_segments)
    integral = cum[whole]
    # Only an edge inside a sample adds a share of it: at a whole edge the next sample is
    # outside the segment, and 0 * NaN would spread a later NaN back into it.
    cut = rest > 0
    frac = rest[cut] / n_segments
    integral[cut] += (frac[:, None] if x.ndim == 2 else frac) * x[whole[cut]]
    return np.diff(integral, axis=0) * (n_segments / t)
