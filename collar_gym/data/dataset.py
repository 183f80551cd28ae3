"""An ordered collection of episodes with the splits the paper uses."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from sklearn.model_selection import StratifiedKFold, train_test_split

from collar_gym.data.channels import resolve_channels
from collar_gym.data.episode import CLASSES, Episode

#: Seed of the dataset's fixed 80/20 split, shared by the environment and the study.
SPLIT_SEED = 0
#: Fraction of the episodes held out as the test part (96 of 479 in the public dataset).
TEST_SIZE = 0.2

Split = Literal["train", "test", "all"]


def check_split(name: str) -> Split:
    """``name`` when it names a part of the fixed split, else a ValueError listing the names."""
    if name not in ("train", "test", "all"):
        raise ValueError(f"unknown split {name!r}: expected 'train', 'test' or 'all'")
    return name  # type: ignore[return-value]


@dataclass
class LoadReport:
    """What a load left out, and why.

    :param skipped: (episode id, or ``meta.csv line N`` without one; reason) for each
        episode left out with ``on_error="skip"``.
    :param unlisted: names of files in ``data/`` that meta.csv does not list (not loaded).
    :param warnings: other remarks that did not stop the load (irregular sampling...).
    """

    skipped: list[tuple[str, str]] = field(default_factory=list)
    unlisted: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    @property
    def clean(self) -> bool:
        return not (self.skipped or self.unlisted or self.warnings)


class Dataset(Sequence[Episode]):
    """Ordered episodes. Indexing by position gives an episode; :meth:`by_id` by id.

    :param episodes: the episodes, in order; ids must be unique.
    :param root: the folder they were loaded from, if any.
    :param report: what loading left out and why (:func:`~collar_gym.data.load_dataset`), if loaded.
    """

    def __init__(
        self, episodes: Sequence[Episode], root: str | None = None, report: LoadReport | None = None
    ) -> None:
        self.episodes: list[Episode] = list(episodes)
        self.root = root
        self.report = report
        self._index = {e.id: i for i, e in enumerate(self.episodes)}
        if len(self._index) != len(self.episodes):
            seen: set[str] = set()
            dup = sorted({e.id for e in self.episodes if e.id in seen or seen.add(e.id)})
            raise ValueError(f"duplicate episode ids: {dup}")

    def __len__(self) -> int:
        return len(self.episodes)

    def __getitem__(self, i):  # type: ignore[override]
        if isinstance(i, slice):
            return Dataset(self.episodes[i], self.root)
        return self.episodes[i]

    def __repr__(self) -> str:
        return f"Dataset({len(self)} episodes, {self.class_counts()})"

    def by_id(self, episode_id: str) -> Episode:
        """The episode of that id; KeyError, naming the dataset, when none has it."""
        if episode_id not in self._index:
            where = f" at {self.root}" if self.root else ""
            raise KeyError(
                f"no episode {episode_id!r} in the dataset{where} ({len(self)} episodes)"
            )
        return self.episodes[self._index[episode_id]]

    @property
    def ids(self) -> list[str]:
        return [e.id for e in self.episodes]

    @property
    def labels(self) -> np.ndarray:
        """Class indices of the episodes, in order (0 mounted, 1 not mounted, 2 jammed)."""
        return np.array([e.label for e in self.episodes], dtype=np.int64)

    @property
    def channels(self) -> tuple[str, ...]:
        """The channels shared by all episodes (those of the first)."""
        return self.episodes[0].channels if self.episodes else ()

    def class_counts(self) -> dict[str, int]:
        """Episodes per class, every class listed."""
        counts = np.bincount(self.labels, minlength=len(CLASSES)) if len(self) else [0] * 3
        return {c: int(n) for c, n in zip(CLASSES, counts, strict=True)}

    def subset(self, indices: Sequence[int] | np.ndarray) -> Dataset:
        """The episodes at the given positions, in that order."""
        return Dataset([self.episodes[int(i)] for i in indices], self.root)

    def select_channels(self, channels: str | Sequence[str]) -> Dataset:
        """Every episode restricted to a channel group (``ft``, ``ft+rot``, ``all``) or names."""
        resolve_channels(channels, self.channels)  # one clear error before touching episodes
        return Dataset([e.select(channels) for e in self.episodes], self.root)

    def split_indices(
        self, seed: int = SPLIT_SEED, test_size: float = TEST_SIZE
    ) -> tuple[np.ndarray, np.ndarray]:
        """Positions of the stratified train and test parts, fixed by ``seed``.

        :raises ValueError: naming the classes with a single episode (stratifying needs two).
        """
        single = [c for c, n in self.class_counts().items() if n == 1]
        if single:
            where = f" at {self.root}" if self.root else ""
            raise ValueError(
                f"the dataset{where} has a single episode of class {' and '.join(map(repr, single))}: "
                "the stratified train/test split needs at least 2 episodes of every class present "
                f"(counts {self.class_counts()})"
            )
        idx = np.arange(len(self))
        train, test = train_test_split(
            idx, test_size=test_size, stratify=self.labels, random_state=seed, shuffle=True
        )
        return np.sort(train), np.sort(test)

    def train_test_split(
        self, seed: int = SPLIT_SEED, test_size: float = TEST_SIZE
    ) -> tuple[Dataset, Dataset]:
        """The stratified 80/20 split, the same for a seed on every call and machine."""
        train, test = self.split_indices(seed, test_size)
        return self.subset(train), self.subset(test)

    def split(self, name: Split, seed: int = SPLIT_SEED) -> Dataset:
        """One part of the fixed split by name: ``train``, ``test`` or ``all``."""
        if check_split(name) == "all":
            return self
        train, test = self.train_test_split(seed)
        return train if name == "train" else test

    def kfold(self, k: int = 10, seed: int = SPLIT_SEED) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """Stratified k-fold over this dataset: yields (train positions, validation positions)."""
        folds = StratifiedKFold(n_splits=k, shuffle=True, random_state=seed)
        yield from folds.split(np.zeros(len(self)), self.labels)


def read_only(dataset: Dataset) -> Dataset:
    """Mark every episode's arrays read-only, as loaded episodes are (in place)."""
    for episode in dataset:
        for array in (episode.signals, episode.time, episode.phases):
            if array is not None:
                array.flags.writeable = False
    return dataset
