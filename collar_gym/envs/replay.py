"""The replay source's table: every episode normalised and zero-padded in one float32 array.

Stepping through a recording is then a slice of this table: no arithmetic per step.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from collar_gym.data import DataError, Dataset, Episode
from collar_gym.preprocessing.normalise import Normaliser


def channel_columns(dataset: Dataset, channels: Sequence[str]) -> list[np.ndarray]:
    """Column indices of ``channels`` in each episode's signals.

    :raises DataError: naming the first episode that lacks a configured channel.
    """
    columns = []
    for episode in dataset:
        missing = [c for c in channels if c not in episode.channels]
        if missing:
            raise DataError(
                f"episode {episode.id} has no channel(s) {missing}: the environment is configured "
                f"for {list(channels)}; the episode has {list(episode.channels)}",
                path=dataset.root,
            )
        columns.append(np.array([episode.channels.index(c) for c in channels], dtype=np.intp))
    return columns


def fit_normaliser(train: Dataset, channels: Sequence[str]) -> Normaliser:
    """Per-channel statistics of ``channels`` over every sample of the training episodes."""
    if len(train) == 0:
        raise ValueError("cannot fit the observation statistics: the training split is empty")
    columns = channel_columns(train, channels)
    return Normaliser().fit(
        [finite_signals(e, c, channels, train.root) for e, c in zip(train, columns, strict=True)]
    )


def finite_signals(
    episode: Episode, columns: np.ndarray, channels: Sequence[str], root: str | None
) -> np.ndarray:
    """The episode's signals in ``columns``, checked to be finite.

    :raises DataError: naming the first sample and channel that is NaN or infinite.
    """
    signals = episode.signals[:, columns]
    bad = ~np.isfinite(signals)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise DataError(
            f"episode {episode.id}: sample {row} of channel {channels[col]!r} is not finite "
            f"({signals[row, col]}); the environment needs finite signals",
            path=root,
        )
    return signals


class ReplayTable:
    """The episodes' chosen channels, normalised, each preceded by ``window - 1`` zero rows.

    The window ending at sample ``p`` (1-based count of samples seen) of episode ``i`` is
    ``data[starts[i] + p - window : starts[i] + p]``: zeros before the first sample, then
    the samples, newest last.

    :param episodes: the episodes to replay.
    :param channels: the channel names, in observation order.
    :param normaliser: fitted statistics of those channels.
    :param window: samples per observation.
    :raises DataError: for an episode without samples, without a configured channel, or
        with a signal that is not finite.
    """

    def __init__(
        self, episodes: Dataset, channels: Sequence[str], normaliser: Normaliser, window: int
    ) -> None:
        columns = channel_columns(episodes, channels)
        self.lengths = np.array([len(e) for e in episodes], dtype=np.int64)
        for episode, n in zip(episodes, self.lengths, strict=True):
            if n == 0:
                raise DataError(f"episode {episode.id} has no samples", path=episodes.root)
        pad = window - 1
        self.starts = pad + np.concatenate([[0], np.cumsum(self.lengths + pad)[:-1]])
        data = np.zeros((int(self.lengths.sum()) + pad * len(episodes), len(channels)), np.float32)
        for episode, cols, start, n in zip(
            episodes, columns, self.starts, self.lengths, strict=True
        ):
            data[start : start + n] = normaliser.transform(
                finite_signals(episode, cols, channels, episodes.root)
            )
        data.setflags(write=False)
        self.data = data
        self.window = window
