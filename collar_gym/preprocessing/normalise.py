"""Per-channel normalisation fitted on training data only."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from sklearn.exceptions import NotFittedError

#: Standard deviations below this are treated as a constant channel (std set to 1).
MIN_STD = 1e-8


class Normaliser:
    """Subtract each channel's mean and divide by its standard deviation.

    The statistics are taken over every time step of every training series together
    (not per episode), so the scale of each channel is kept across episodes: a jam's
    larger torque stays larger. A constant channel (std below :data:`MIN_STD`) gets
    std 1, so it maps to zeros instead of NaN.

    :param mean: per-channel means, for a fitted normaliser restored from its state.
    :param std: per-channel standard deviations, likewise.
    :raises ValueError: unless both or neither are given, as finite lists of one value per
        channel, every std positive.
    """

    def __init__(self, mean: np.ndarray | None = None, std: np.ndarray | None = None) -> None:
        if (mean is None) != (std is None):
            raise ValueError("give both mean and std, or neither")
        self.mean_ = None if mean is None else np.asarray(mean, dtype=np.float64)
        self.std_ = None if std is None else np.asarray(std, dtype=np.float64)
        if self.mean_ is not None:
            # a restored state is checked here: broadcasting would hide a short list
            if self.mean_.ndim != 1 or self.std_.shape != self.mean_.shape:
                raise ValueError(
                    f"mean and std must be lists of one value per channel, got shapes "
                    f"{self.mean_.shape} and {self.std_.shape}"
                )
            if not (np.isfinite(self.mean_).all() and np.isfinite(self.std_).all()):
                raise ValueError("mean and std must be finite")
            if not (self.std_ > 0).all():
                raise ValueError(f"std must be positive, got {self.std_.tolist()}")

    @property
    def fitted(self) -> bool:
        return self.mean_ is not None

    def fit(self, series: np.ndarray | Sequence[np.ndarray]) -> Normaliser:
        """Fit the per-channel statistics.

        It holds one float64 copy of all the samples (the variance's squares are taken in
        it), and its statistics are, to the bit, NumPy's ``mean`` and ``std`` over them.

        :param series: an (N, T, C) array, or a sequence of (T_i, C) arrays of any lengths.
        :return: self.
        """
        arrays = [np.asarray(s) for s in series]
        if not arrays:
            raise ValueError("cannot fit a normaliser on no series")
        for i, a in enumerate(arrays):
            if a.ndim != 2:
                raise ValueError(
                    f"series {i} has shape {a.shape}: expected (T, C) series, in a sequence "
                    "or as one (N, T, C) array"
                )
        widths = {a.shape[1] for a in arrays}
        if len(widths) != 1:
            raise ValueError(f"expected (T, C) series with one channel count, got widths {widths}")
        # cast while copying: no float64 copy of each series beside the joined one
        samples = np.concatenate(arrays, axis=0, dtype=np.float64, casting="unsafe")
        if len(samples) == 0:
            raise ValueError("cannot fit a normaliser on series without samples")
        self.mean_ = samples.mean(axis=0)
        # what ndarray.std computes, (x - mean)^2 summed over axis 0 / n, in place
        samples -= self.mean_
        samples *= samples
        std = np.sqrt(samples.sum(axis=0) / len(samples))
        self.std_ = np.where(std < MIN_STD, 1.0, std)
        return self

    def _check(self, x: np.ndarray) -> np.ndarray:
        if not self.fitted:
            raise NotFittedError("the normaliser is not fitted: call fit() on training data first")
        x = np.asarray(x)
        if x.ndim == 0 or x.shape[-1] != len(self.mean_):
            raise ValueError(
                f"expected {len(self.mean_)} channels on the last axis, got shape {x.shape}"
            )
        return x

    def transform(self, x: np.ndarray) -> np.ndarray:
        """``(x - mean) / std`` per channel; ``x`` of shape (..., C). Returns float64."""
        x = self._check(x)
        return (x - self.mean_) / self.std_

    def inverse_transform(self, z: np.ndarray) -> np.ndarray:
        """``z * std + mean`` per channel, undoing :meth:`transform`. Returns float64."""
        z = self._check(z)
        return z * self.std_ + self.mean_

    def to_dict(self) -> dict[str, Any]:
        """The fitted state as JSON-ready lists (floats round-trip exactly through JSON)."""
        if not self.fitted:
            return {"mean": None, "std": None}
        return {"mean": self.mean_.tolist(), "std": self.std_.tolist()}

    @classmethod
    def from_dict(cls, state: dict[str, Any]) -> Normaliser:
        """A normaliser restored from :meth:`to_dict`."""
        return cls(state["mean"], state["std"])
