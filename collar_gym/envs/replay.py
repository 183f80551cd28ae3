"""The replay source's table: every episode normalised and zero-padded in one float32 array.

Stepping through a recording is then a slice of this table, with no arithmetic per step.
For a dataset folder the table and its statistics are stored once inside the folder's
dataset cache entry (:mod:`collar_gym.data.cache`; so they go when the entry goes) and
memory-mapped, so every process replaying that folder (the workers of an async vector
environment, say) shares one copy in the page cache. For a ``Dataset`` object the table is
built in memory once per process and shared by the environments given that same object
(the copies of a ``DummyVecEnv``, say): treat the object as read-only once given.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
import weakref
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from collar_gym.data import DataError, Dataset, Episode
from collar_gym.data.value_checks import non_finite
from collar_gym.preprocessing.normalise import Normaliser

#: Bump when the table's layout or its statistics change: older entries are then ignored.
TABLE_VERSION = 1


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


def finite_signals(
    episode: Episode, columns: np.ndarray, channels: Sequence[str], root: str | None
) -> np.ndarray:
    """The episode's signals in ``columns``, checked to be finite.

    :raises DataError: naming the first sample and channel that is NaN or infinite.
    """
    signals = episode.signals[:, columns]
    bad = non_finite(signals)
    if bad is not None:
        _, row, col = bad
        raise DataError(
            f"episode {episode.id}: sample {row} of channel {channels[col]!r} is not finite "
            f"({signals[row, col]}); the environment needs finite signals",
            path=root,
        )
    return signals


def fit_normaliser(train: Dataset, channels: Sequence[str]) -> Normaliser:
    """Per-channel statistics of ``channels`` over every sample of the training episodes."""
    if len(train) == 0:
        raise ValueError("cannot fit the observation statistics: the training split is empty")
    columns = channel_columns(train, channels)
    return Normaliser().fit(
        [finite_signals(e, c, channels, train.root) for e, c in zip(train, columns, strict=True)]
    )


class ReplayTable:
    """Episodes' chosen channels, normalised, each preceded by ``window - 1`` zero rows.

    The window ending at sample ``p`` (1-based count of samples seen) of episode ``i`` is
    ``data[starts[i] + p - window : starts[i] + p]``: zeros before the first sample, then
    the samples, newest last.

    :param data: the (rows, C) float32 table (in memory or memory-mapped), read-only.
    :param lengths: samples of each episode, in table order.
    :param window: samples per observation.
    """

    def __init__(self, data: np.ndarray, lengths: np.ndarray, window: int) -> None:
        pad = window - 1
        self.lengths = np.asarray(lengths, dtype=np.int64)
        self.starts = pad + np.concatenate([[0], np.cumsum(self.lengths + pad)[:-1]]).astype(
            np.int64
        )
        expected = int(self.lengths.sum()) + pad * len(self.lengths)
        if data.shape[0] != expected:
            raise ValueError(f"table of {data.shape[0]} rows, expected {expected}")
        self.data = data
        self.window = window

    @classmethod
    def build(
        cls, episodes: Dataset, channels: Sequence[str], normaliser: Normaliser, window: int
    ) -> ReplayTable:
        """Normalise and pad ``episodes`` into a new in-memory table.

        :raises DataError: for an episode without samples, without a configured channel, or
            with a signal that is not finite.
        """
        columns = channel_columns(episodes, channels)
        lengths = np.array([len(e) for e in episodes], dtype=np.int64)
        for episode, n in zip(episodes, lengths, strict=True):
            if n == 0:
                raise DataError(f"episode {episode.id} has no samples", path=episodes.root)
        pad = window - 1
        data = np.zeros((int(lengths.sum()) + pad * len(episodes), len(channels)), np.float32)
        table = cls(data, lengths, window)
        for episode, cols, start, n in zip(episodes, columns, table.starts, lengths, strict=True):
            data[start : start + n] = normaliser.transform(
                finite_signals(episode, cols, channels, episodes.root)
            )
        data.flags.writeable = False
        return table


#: In-memory tables by dataset object, then by (channels, window); gone with the object.
_built: weakref.WeakKeyDictionary[Dataset, dict[tuple, tuple[ReplayTable, Normaliser]]] = (
    weakref.WeakKeyDictionary()
)


def memory_table(
    dataset: Dataset, train: Dataset, channels: Sequence[str], window: int
) -> tuple[ReplayTable, Normaliser]:
    """The table of all of ``dataset``'s episodes and the statistics of ``train``, in memory.

    Built on the first call for this dataset object, channels and window; later calls in
    the same process return the same (read-only) table.
    """
    tables = _built.setdefault(dataset, {})
    key = (tuple(channels), window)
    if key not in tables:
        normaliser = fit_normaliser(train, channels)
        tables[key] = ReplayTable.build(dataset, channels, normaliser, window), normaliser
    return tables[key]


def shared_table(
    dataset: Dataset, train: Dataset, channels: Sequence[str], window: int, entry: Path
) -> tuple[ReplayTable, Normaliser]:
    """The table of all of ``dataset``'s episodes and the statistics of ``train``, from the cache.

    Built and stored on first use; later calls (in any process) memory-map the stored table.
    When the cache cannot be written, warns and returns the table built in memory.

    :param dataset: the episodes as loaded from their folder.
    :param train: its training split, for the statistics.
    :param entry: the folder's dataset cache entry, which holds this content's tables.
    """
    ident = {"version": TABLE_VERSION, "channels": list(channels), "window": window}
    folder = entry / "env" / hashlib.sha256(json.dumps(ident).encode()).hexdigest()[:16]
    lengths = np.array([len(e) for e in dataset], dtype=np.int64)
    stats_file, table_file = folder / "stats.json", folder / "table.npy"
    if stats_file.is_file() and table_file.is_file():
        try:
            stats = json.loads(stats_file.read_text())
            data = np.asarray(np.load(table_file, mmap_mode="r"))
            expected = (int(lengths.sum()) + len(lengths) * (window - 1), len(channels))
            if data.shape != expected or data.dtype != np.float32:
                raise ValueError(
                    f"{table_file} holds {data.dtype} {data.shape}, expected float32 {expected} "
                    "for these episodes and window"
                )
            normaliser = Normaliser.from_dict(stats)
            if normaliser.mean_.shape != (len(channels),):
                raise ValueError(
                    f"{stats_file} holds statistics of {len(normaliser.mean_)} channels, "
                    f"expected {len(channels)}"
                )
            data.flags.writeable = False
            return ReplayTable(data, lengths, window), normaliser
        except (OSError, ValueError, KeyError) as error:
            warnings.warn(f"ignoring a broken table cache {folder}: {error}", stacklevel=3)
    normaliser = fit_normaliser(train, channels)
    table = ReplayTable.build(dataset, channels, normaliser, window)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        _write_atomic(table_file, lambda f: np.save(f, table.data))
        # the statistics go last: their file marks a complete entry
        _write_atomic(stats_file, lambda f: f.write(json.dumps(normaliser.to_dict()).encode()))
    except OSError as error:
        warnings.warn(f"could not store the environment's table in {folder}: {error}", stacklevel=3)
    return table, normaliser


def _write_atomic(path: Path, write) -> None:
    """Write through a temporary file renamed into place: readers never see half a file."""
    tmp = path.with_name(f"{path.name}.tmp-{os.getpid()}")
    with open(tmp, "wb") as f:
        write(f)
    os.replace(tmp, path)
