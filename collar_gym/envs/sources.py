"""Where ``CollarScrew-v0``'s attempts come from: a replayed dataset or the live simulator.

Both sources stand behind one interface, :class:`AttemptSource`: the environment starts an
attempt, advances it by its stride, reads the newest window of normalised samples, the
phase and the clock, and asks for the true outcome once the agent decides. Each source
owns how it does so: :class:`ReplaySource` slices a precomputed table
(:mod:`collar_gym.envs.replay`), :class:`SimSource` steps a
:class:`~collar_gym.simulation.LiveEpisode` and normalises its samples as they arrive
(:mod:`collar_gym.envs.live`). The methods run on every step: they are kept cheap.
"""

from __future__ import annotations

import copy
import warnings
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from collar_gym.data import PHASES, Dataset, Episode, check_split
from collar_gym.envs.live import LiveWindow
from collar_gym.envs.replay import fit_normaliser, memory_table, shared_table
from collar_gym.preprocessing.normalise import Normaliser
from collar_gym.preprocessing.sync import contact_time

if TYPE_CHECKING:
    from numpy.random import Generator

    from collar_gym.simulation import LiveEpisode, SimParams


class AttemptSource(ABC):
    """One screwing attempt at a time, sample by sample.

    After :meth:`start`, :attr:`elapsed` is the seconds from the attempt's first sample to
    the newest one seen, and :attr:`t0` the first sample's time on the attempt's own clock
    (the one its events use).
    """

    #: The training split's statistics the samples are normalised with.
    normaliser: Normaliser
    #: The episodes replayed (None for the live source).
    dataset: Dataset | None
    #: Seconds between two samples.
    period: float
    t0: float = 0.0
    elapsed: float = 0.0

    @abstractmethod
    def start(self, rng: Generator, choice: Any, reseeded: bool) -> str:
        """Begin an attempt with its first sample seen; return its episode id.

        :param rng: the environment's RNG (the order of replay, the simulator's conditions).
        :param choice: ``options["episode"]`` of the reset (None: the source's next one).
        :param reseeded: whether the reset was seeded (replay then starts a new order).
        """

    @abstractmethod
    def position(self, choice: Any, option: str = "episode") -> int:
        """The position of a recorded episode chosen by its position or id.

        :param option: the reset option that chose it, for the message.
        :raises ValueError: naming ``options[option]`` and what it may be (the live source
            has no recorded episodes).
        """

    @abstractmethod
    def at_end(self) -> bool:
        """Whether the newest sample seen is the attempt's last."""

    @abstractmethod
    def advance(self) -> None:
        """Observe ``stride`` more samples (fewer at the end) and update :attr:`elapsed`."""

    @abstractmethod
    def signals(self) -> np.ndarray:
        """A fresh (window, C) float32 array: the newest samples, normalised, newest last."""

    @abstractmethod
    def phase(self) -> str:
        """The process phase at the newest sample (``"unknown"`` where not labelled)."""

    @abstractmethod
    def conclude(self) -> tuple[int, float | None]:
        """The attempt's true class index and jam onset (None if unknown), once decided."""

    @abstractmethod
    def in_contact(self) -> bool:
        """Whether the newest sample is at or past the first contact (True where unknown)."""

    @abstractmethod
    def current_episode(self) -> Episode | None:
        """The recorded episode being replayed (None for the live source)."""

    @abstractmethod
    def played_episode(self) -> Episode:
        """The whole attempt: the recording, or the live one played out to its end.

        Read-only: the attempt goes on where it was (the live source plays a copy out).
        """

    @abstractmethod
    def frame(self, verdict: str | None, over: bool) -> np.ndarray:
        """An RGB frame of the attempt now (after a verdict, of the decision)."""


@dataclass(frozen=True, slots=True)
class ReplayedEpisode:
    """What starting a replayed episode needs, looked up once per episode of the split.

    :param episode: the episode.
    :param time: its sample times (s, its own clock).
    :param t0: its first sample's time.
    :param phase_codes: its phase codes as bytes (indexing them is cheaper than indexing a
        numpy array), None without phase labels.
    :param length: its samples.
    :param start: the table row of its first sample.
    :param label: its true class index.
    :param jam_onset: its ``jam_onset`` event (s, its own clock), None if it has none.
    :param first_contact: its first contact (s, its own clock): its event, else detected from
        its forces (:func:`~collar_gym.preprocessing.contact_time`), None if neither.
    """

    episode: Episode
    time: np.ndarray
    t0: float
    phase_codes: bytes | None
    length: int
    start: int
    label: int
    jam_onset: float | None
    first_contact: float | None


class ReplaySource(AttemptSource):
    """The episodes of one split of a dataset, in a new random order each pass.

    :param data: the whole dataset.
    :param cache_entry: its dataset cache entry, where the table is stored and shared (None:
        the table is built in memory, once per process and dataset object).
    :param train: its training split, for the statistics.
    :param split: the part replayed: ``"train"``, ``"test"`` or ``"all"``.
    :param channels: the channel names, in observation order.
    :param window: samples per observation.
    :param stride: samples a wait advances.
    """

    def __init__(
        self,
        data: Dataset,
        cache_entry: Path | None,
        train: Dataset,
        split: str,
        channels: Sequence[str],
        window: int,
        stride: int,
    ) -> None:
        positions = split_positions(data, split)
        self.dataset = data.subset(positions)
        longest = max(len(e) for e in data)
        if window > longest:
            # the table pads every episode with window - 1 zero rows, so its memory grows
            # with the window while the observations gain only padding
            warnings.warn(
                f"window={window} samples is longer than the longest episode of the dataset "
                f"({longest} samples): every observation is partly zero padding, "
                f"and the replay table holds {window - 1} padding rows for each of its "
                f"{len(data)} episodes",
                stacklevel=4,
            )
        if cache_entry is None:
            self.table, self.normaliser = memory_table(data, train, channels, window)
        else:
            self.table, self.normaliser = shared_table(data, train, channels, window, cache_entry)
        self.records = [
            ReplayedEpisode(
                e, e.time, float(e.time[0]), None if e.phases is None else e.phases.tobytes(),
                len(e), int(self.table.starts[i]), e.label, e.events.get("jam_onset"),
                contact_time(e),
            )
            for i, e in zip(positions, self.dataset, strict=True)
        ]  # fmt: skip
        self.period = float(np.median([e.period for e in self.dataset]))
        self.channels = tuple(channels)
        self.window, self.stride = window, stride
        self._data = self.table.data  # read on every step
        self._order = np.zeros(0, dtype=np.int64)
        self._cursor = 0
        self.current: ReplayedEpisode | None = None
        self.seen = 0

    def start(self, rng: Generator, choice: Any, reseeded: bool) -> str:
        if reseeded:
            self._order, self._cursor = self._order[:0], 0
        self.current = self.records[self._pick(rng, choice)]
        self.t0 = self.current.t0
        self.seen = 1
        self.elapsed = 0.0
        return self.current.episode.id

    def at_end(self) -> bool:
        return self.seen == self.current.length

    def advance(self) -> None:
        current = self.current
        self.seen = min(self.seen + self.stride, current.length)
        self.elapsed = float(current.time[self.seen - 1]) - self.t0

    def signals(self) -> np.ndarray:
        end = self.current.start + self.seen
        return self._data[end - self.window : end].copy()

    def phase(self) -> str:
        codes = self.current.phase_codes
        return "unknown" if codes is None else PHASES[codes[self.seen - 1]]

    def conclude(self) -> tuple[int, float | None]:
        return self.current.label, self.current.jam_onset

    def in_contact(self) -> bool:
        contact = self.current.first_contact
        return contact is None or self.t0 + self.elapsed >= contact

    def current_episode(self) -> Episode | None:
        return None if self.current is None else self.current.episode

    def played_episode(self) -> Episode:
        return self.current.episode

    def frame(self, verdict: str | None, over: bool) -> np.ndarray:
        from collar_gym.envs.rendering import signals_frame  # matplotlib only when drawing

        return signals_frame(self.current.episode, self.channels, self.seen, verdict)

    def position(self, choice: Any, option: str = "episode") -> int:
        ids = self.dataset.ids
        if isinstance(choice, str):
            return ids.index(choice) if choice in ids else _no_episode(choice, self.dataset, option)
        # an integer, never a float, a bool or an array cut down to one
        if isinstance(choice, bool) or not isinstance(choice, (int, np.integer)):
            _no_episode(choice, self.dataset, option)
        if not 0 <= int(choice) < len(self.dataset):
            _no_episode(choice, self.dataset, option)
        return int(choice)

    def _pick(self, rng: Generator, choice: Any) -> int:
        """The position of the next episode: ``choice``, or the next of the order."""
        if choice is not None:
            return self.position(choice)
        if self._cursor == len(self._order):
            self._order, self._cursor = rng.permutation(len(self.dataset)), 0
        index = int(self._order[self._cursor])
        self._cursor += 1
        return index


class SimSource(AttemptSource):
    """A new simulated attempt at every start, its conditions drawn from the environment's RNG.

    :param train: the training split whose statistics normalise the samples, so a policy
        sees the same scale live and in replay.
    :param channels: the channel names, in observation order.
    :param window: samples per observation.
    :param stride: samples a wait advances.
    :param params: the simulator's protocol and model (None: the lab's protocol).
    :param render: whether frames will be drawn (the decision's scene is then kept).
    """

    dataset = None

    def __init__(
        self,
        train: Dataset,
        channels: Sequence[str],
        window: int,
        stride: int,
        params: SimParams | None,
        render: bool,
    ) -> None:
        from collar_gym.simulation import Simulator

        self.normaliser = fit_normaliser(train, channels)
        self.simulator = Simulator(params)
        self.period = self.simulator.params.period
        self.stride = stride
        self.render = render
        self.buffer = LiveWindow(channels, self.normaliser, window)
        self.live: LiveEpisode | None = None
        self._decision_frame: np.ndarray | None = None
        self._played: Episode | None = None  # the running attempt played out by a copy

    def start(self, rng: Generator, choice: Any, reseeded: bool) -> str:
        from collar_gym.simulation import Conditions

        if choice is not None:
            self.position(choice)
        conditions = Conditions.sample(rng, self.simulator.params)
        episode_id = f"sim-{conditions.seed:010d}"
        self.live = self.simulator.start(conditions, episode_id)
        self._played = None
        self.buffer.clear()
        self.buffer.push(self.live.step())
        self.elapsed = 0.0
        return episode_id

    def position(self, choice: Any, option: str = "episode") -> int:
        raise ValueError(f"options[{option!r}] picks a recorded episode: use source='replay'")

    def at_end(self) -> bool:
        return self.live.done

    def advance(self) -> None:
        live, buffer = self.live, self.buffer
        for _ in range(self.stride):
            buffer.push(live.step())
            if live.done:
                break
        # the newest sample's stamp, jitter included: the played episode's clock
        self.elapsed = live.last_time

    def signals(self) -> np.ndarray:
        return self.buffer.latest()

    def phase(self) -> str:
        return self.live.last_phase

    def conclude(self) -> tuple[int, float | None]:
        if self.render:  # the scene of the decision, before the attempt is played out
            self._decision_frame = self.live.render()
        episode = self.live.finish()
        return episode.label, episode.events.get("jam_onset")

    def in_contact(self) -> bool:
        return "first_contact" in self.live.events

    def current_episode(self) -> Episode | None:
        return None

    def played_episode(self) -> Episode:
        live = self.live
        if live.done:
            return live.finish()
        # a running attempt: play a copy out, so the agent's attempt goes on where it was (the
        # copy gives the same episode: the simulation is deterministic given its conditions,
        # and its noise is drawn up front); kept, as the attempt's end does not change
        if self._played is None:
            self._played = copy.deepcopy(live).finish()
        return self._played

    def frame(self, verdict: str | None, over: bool) -> np.ndarray:
        # after a verdict the simulator has played the attempt out: show the decision's scene
        return self._decision_frame if over else self.live.render()


def load_source_dataset(
    dataset: str | PathLike[str] | Dataset | None,
) -> tuple[Dataset, Path | None]:
    """The dataset, and its dataset cache entry when this call loaded it from a folder.

    A ``Dataset`` object gets no entry: it may have been changed since it was loaded.
    """
    if isinstance(dataset, Dataset):
        return dataset, None
    from collar_gym.data import dataset_cache_entry
    from collar_gym.sources import resolve_dataset

    data = resolve_dataset(dataset)
    if data.root is None:
        return data, None
    # the entry of the folder's content as resolve_dataset loaded it (default options)
    entry = dataset_cache_entry(data.root)
    return data, entry if entry is not None and entry.is_dir() else None


def split_positions(dataset: Dataset, name: str) -> np.ndarray:
    """Positions of one part of the dataset's fixed split, or an error saying why there is none."""
    where = f" at {dataset.root}" if dataset.root else ""
    check_split(name)
    if len(dataset) == 0:
        raise ValueError(f"the dataset{where} has no episodes")
    if name == "all":
        return np.arange(len(dataset))
    try:
        train, test = dataset.split_indices()
    except ValueError as error:
        raise ValueError(
            f"cannot take the {name!r} split of the dataset{where} ({len(dataset)} episodes, "
            f"{dataset.class_counts()}): {error}"
        ) from error
    positions = train if name == "train" else test
    if len(positions) == 0:
        raise ValueError(f"the {name!r} split of the dataset{where} has no episodes")
    return positions


def _no_episode(choice: Any, dataset: Dataset, option: str = "episode") -> int:
    if option == "episode":
        given, more = f"options['episode']={choice!r}", ", or None for the next episode"
    else:
        given, more = f"options[{option!r}] holds {choice!r}", ""
    raise ValueError(
        f"{given}: expected an integer position in [0, {len(dataset)}), an episode id of the "
        f"split{more}"
    )
