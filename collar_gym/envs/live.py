"""The simulation source's window: samples of a live episode, normalised as they arrive."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from collar_gym.data import CHANNELS
from collar_gym.preprocessing.normalise import Normaliser


class LiveWindow:
    """A growing buffer of normalised samples, preceded by ``window - 1`` zero rows.

    :param channels: the channel names, in observation order (a subset of
        :data:`~collar_gym.data.CHANNELS`, the layout of a simulated sample).
    :param normaliser: fitted statistics of those channels.
    :param window: samples per observation.
    :param capacity: samples to reserve at first; the buffer doubles when full.
    """

    def __init__(
        self, channels: Sequence[str], normaliser: Normaliser, window: int, capacity: int = 8192
    ) -> None:
        self.columns = np.array([CHANNELS.index(c) for c in channels], dtype=np.intp)
        self.mean = normaliser.mean_.astype(np.float32)
        self.inv_std = (1.0 / normaliser.std_).astype(np.float32)
        self.window = window
        self.buffer = np.zeros((window - 1 + capacity, len(channels)), np.float32)
        self.end = window - 1

    def clear(self) -> None:
        """Forget the samples: the next window is all zeros."""
        self.buffer[: self.end] = 0.0
        self.end = self.window - 1

    def push(self, sample: np.ndarray) -> None:
        """Append one raw (18,) sample."""
        if self.end == len(self.buffer):
            grown = np.zeros((2 * len(self.buffer), self.buffer.shape[1]), np.float32)
            grown[: self.end] = self.buffer
            self.buffer = grown
        row = self.buffer[self.end]
        np.subtract(sample[self.columns], self.mean, out=row)
        row *= self.inv_std
        self.end += 1

    def latest(self) -> np.ndarray:
        """A copy of the last ``window`` rows, newest last."""
        return self.buffer[self.end - self.window : self.end].copy()
