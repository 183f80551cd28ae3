"""One screwing attempt: its signals, outcome, phases and events."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from enum import Enum
from typing import Any

import numpy as np

from collar_gym.data.channels import CHANNELS, resolve_channels


class Outcome(str, Enum):
    """How a screwing attempt ended. The integer code is the class index used everywhere."""

    MOUNTED = "mounted"
    NOT_MOUNTED = "not_mounted"
    JAMMED = "jammed"

    @property
    def code(self) -> int:
        return CLASSES.index(self.value)


#: Class names in class-index order (0 mounted, 1 not mounted, 2 jammed).
CLASSES: tuple[str, ...] = ("mounted", "not_mounted", "jammed")

#: Phase names in phase-code order; per-step phase labels hold these codes.
PHASES: tuple[str, ...] = ("alignment", "backspin", "screwing")

#: Event names the project records (seconds from the start of the recording).
EVENTS: tuple[str, ...] = ("first_contact", "thread_engagement", "jam_onset")

#: The robot's RSI cycle: one sample every 12 ms.
SAMPLE_PERIOD = 0.012


@dataclass(eq=False)
class Episode:
    """A recorded (or simulated) screwing attempt.

    :param id: the sample id, also the stem of its CSV file.
    :param outcome: how the attempt ended.
    :param signals: float32 array of shape (T, C), channels in the dataset's column order.
    :param time: float64 array of shape (T,), seconds from the start of the recording.
    :param channels: the names of the C columns of ``signals``.
    :param period: the nominal sample period in seconds.
    :param phases: optional int8 array of shape (T,) of codes into :data:`PHASES`.
    :param events: event times in seconds, keys from :data:`EVENTS` or others.
    :param source: where the episode comes from (``"real"``, ``"sim"``...).
    :param meta: free metadata (simulation conditions, extra columns...).
    """

    id: str
    outcome: Outcome
    signals: np.ndarray
    time: np.ndarray
    channels: tuple[str, ...] = CHANNELS
    period: float = SAMPLE_PERIOD
    phases: np.ndarray | None = None
    events: dict[str, float] = field(default_factory=dict)
    source: str = "real"
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.outcome = Outcome(self.outcome)
        self.channels = tuple(self.channels)
        if self.signals.ndim != 2 or self.signals.shape[1] != len(self.channels):
            raise ValueError(
                f"episode {self.id}: signals of shape {self.signals.shape} do not match "
                f"{len(self.channels)} channels"
            )
        if self.time.shape != (self.signals.shape[0],):
            raise ValueError(
                f"episode {self.id}: time of shape {self.time.shape} does not match "
                f"{self.signals.shape[0]} samples"
            )
        if self.phases is not None and self.phases.shape != self.time.shape:
            raise ValueError(f"episode {self.id}: phases do not match {len(self.time)} samples")

    def __len__(self) -> int:
        return int(self.signals.shape[0])

    @property
    def label(self) -> int:
        """The class index of the outcome."""
        return self.outcome.code

    @property
    def duration(self) -> float:
        """Seconds from the first to the last sample."""
        return float(self.time[-1] - self.time[0]) if len(self) else 0.0

    def since_start(self, event: str) -> float | None:
        """Seconds from the first sample to ``event`` (None when the episode has no such
        event): the clock of an environment's ``elapsed`` and ``decision_time``, while
        :attr:`events` are on the episode's own clock, which need not start at 0."""
        at = self.events.get(event)
        return None if at is None else float(at - self.time[0])

    def channel(self, name: str) -> np.ndarray:
        """The samples of one channel, shape (T,)."""
        if name not in self.channels:
            raise KeyError(
                f"episode {self.id} has no channel {name!r}; it has {list(self.channels)}"
            )
        return self.signals[:, self.channels.index(name)]

    def select(self, channels: str | Sequence[str]) -> Episode:
        """A view of this episode restricted to some channels (a group name or a list)."""
        names = resolve_channels(channels, self.channels)
        idx = [self.channels.index(n) for n in names]
        return replace(self, signals=self.signals[:, idx], channels=names)

    def phase_at(self, step: int) -> str | None:
        """The phase name at a sample index, or None without phase labels."""
        return None if self.phases is None else PHASES[int(self.phases[step])]
