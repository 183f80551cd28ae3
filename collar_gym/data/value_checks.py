"""The checks on a data file's values (finite, time increasing, float32 range) and its sampling,
and the finite-number check the settings (environment arguments, simulator parameters) share."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from collar_gym.data.channels import CHANNELS, COLUMNS, VELOCITY_CHANNELS
from collar_gym.data.episode import SAMPLE_PERIOD
from collar_gym.data.errors import DataError

#: The largest seed a run takes: SB3 seeds NumPy's global generator with it, which takes 32 bits.
SEED_MAX = 2**32 - 1


def real_number(value: object) -> bool:
    """A finite int or float, plain or numpy (a bool is not a number here)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        return False
    return bool(np.isfinite(value))


def non_finite(values: np.ndarray) -> tuple[int, int, int] | None:
    """How many entries of the (T, C) ``values`` are NaN or infinite, and the sample and
    column of the first: ``(count, row, column)``; None when every entry is finite."""
    bad = ~np.isfinite(values)
    if not bad.any():
        return None
    row, column = np.argwhere(bad)[0]
    return int(bad.sum()), int(row), int(column)


#: A step further than this factor from the median step counts as irregular sampling.
IRREGULAR_STEP = 0.5
#: Seconds: a median time step above it is taken for time written in another unit.
SLOWEST_STEP = 0.5
#: Problems of one kind listed per file before the rest are counted in one line.
MAX_LISTED = 10


class Problems:
    """Collects the problems of one file, listing at most :data:`MAX_LISTED` of each kind."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.errors: list[DataError] = []
        self._count: Counter[str] = Counter()

    def add(
        self, kind: str, message: str, row: int | None = None, column: str | None = None
    ) -> None:
        self._count[kind] += 1
        if self._count[kind] <= MAX_LISTED:
            self.errors.append(DataError(message, self.path, row, column))

    def close(self) -> list[DataError]:
        for kind, n in self._count.items():
            if n > MAX_LISTED:
                self.errors.append(DataError(f"{n - MAX_LISTED} more {kind} not listed", self.path))
        return self.errors


def check_values(
    values: np.ndarray, reported, lines: np.ndarray, problems: Problems
) -> tuple[np.ndarray, np.ndarray, float]:
    """NaN and infinity, time that does not increase, values beyond float32.

    :return: time (float64, contiguous), signals (float32) and the median time step.
    """
    bad = ~np.isfinite(values)
    if reported is not None:
        bad &= ~reported
    for r, c in np.argwhere(bad):
        kind = "NaN" if np.isnan(values[r, c]) else "infinity"
        problems.add(
            "NaN or infinite values",
            f"{kind} is not allowed: expected a finite number",
            int(lines[r]),
            COLUMNS[c],
        )
    time = values[:, 0]
    for i in np.flatnonzero(np.diff(time) <= 0):
        problems.add(
            "times that do not increase",
            f"time {float(time[i + 1])!r} does not increase from {float(time[i])!r} on line {lines[i]}: "
            "time must grow strictly from row to row",
            int(lines[i + 1]), "time",
        )  # fmt: skip
    with np.errstate(over="ignore"):
        signals = values[:, 1:].astype(np.float32)
    for r, c in np.argwhere(np.isfinite(values[:, 1:]) & ~np.isfinite(signals)):
        problems.add(
            "values beyond float32",
            f"{float(values[r, c + 1])!r} does not fit a float32",
            int(lines[r]),
            CHANNELS[c],
        )
    steps = np.diff(time)
    # to the nanosecond: decimal time stamps (0.012, 0.024...) leave float noise in the steps
    # whose median moves with the file's length, and recordings of one clock must agree
    period = (
        round(float(np.median(steps)), 9) if steps.size and np.all(steps > 0) else SAMPLE_PERIOD
    )
    return np.ascontiguousarray(time), signals, period


def sampling_warnings(time: np.ndarray, lines: np.ndarray, path: Path) -> list[DataError]:
    """Warnings for a median step too slow for seconds (time in milliseconds?) and for
    time steps that stray far from the median step."""
    steps = np.diff(time)
    if steps.size < 2:
        return []
    median = float(np.median(steps))
    slow = []
    if median > SLOWEST_STEP:
        slow = [DataError(
            f"the median time step is {median:.6g} s, a force/torque recording slower than "
            f"one sample per {SLOWEST_STEP:g} s: is time in milliseconds? expected seconds "
            f"(the public dataset's step is {SAMPLE_PERIOD:g} s)",
            path, row=int(lines[1]), column="time",
        )]  # fmt: skip
    irregular = np.flatnonzero(np.abs(steps - median) > IRREGULAR_STEP * median)
    if not irregular.size:
        return slow
    first = int(irregular[0])
    return slow + [DataError(
        f"irregular sampling: {irregular.size} of {steps.size} time steps differ from the median "
        f"step {median:.6g} s by more than {IRREGULAR_STEP:.0%} (first: {steps[first]:.6g} s)",
        path, row=int(lines[first + 1]), column="time",
    )]  # fmt: skip


@dataclass
class DatasetRemarks:
    """The remarks on a dataset as a whole, gathered file by file (the loader and the
    validator alike): episodes of several sample periods, files without velocity columns,
    data columns beyond the layout's that are ignored."""

    periods: list[float] = field(default_factory=list)
    derived_velocities: int = 0
    ignored: Counter[str] = field(default_factory=Counter)

    def add(self, period: float, derived_velocities: bool, ignored: Sequence[str]) -> None:
        """One loaded episode: its sample period, whether its velocities were derived, and
        the columns of its file that were ignored."""
        self.periods.append(period)
        self.derived_velocities += derived_velocities
        self.ignored.update(ignored)

    def messages(self) -> list[str]:
        """One line per remark, none when there is nothing to say."""
        out = []
        counts = Counter(self.periods)
        if len(counts) > 1:
            listed = ", ".join(f"{p:g} s: {n}" for p, n in counts.most_common())
            out.append(
                f"the episodes have {len(counts)} sample periods ({listed}): expected one "
                "clock for a dataset; windows and strides count samples"
            )
        if self.derived_velocities:
            out.append(
                f"{self.derived_velocities} data file(s) have no velocity columns "
                f"({', '.join(VELOCITY_CHANNELS)}): derived from the pose, central differences "
                "over the time stamps"
            )
        if self.ignored:
            listed = ", ".join(f"{name} ({n} file(s))" for name, n in self.ignored.most_common())
            out.append(
                f"columns beyond the layout's, ignored: {listed}; extra_columns='keep' keeps "
                "them in episode.meta['extra']"
            )
        return out
