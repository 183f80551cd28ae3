"""Baseline stopping rules: the end of the recording, never abort, abort at contact, schedules,
the true outcome at the first contact and at the end."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from agents.stopping.formulation import Formulation
from agents.stopping.rule import WAIT, Rule, mean_pin_cost
from agents.trace_arrays import TraceArrays
from collar_gym.costs import MOUNTED


@dataclass
class FullLength(Rule):
    """The model's verdict at the recording's end (``bayes``: the Bayes verdict there)."""

    formulation: Formulation | None = None
    name: str = "full_length"

    def __post_init__(self) -> None:
        if self.formulation is not None and self.name == "full_length":
            self.name = "full_length_bayes"

    def step(self, k, raw, cal, t, ready, at_end):
        verdict = raw.argmax(-1) if self.formulation is None else self.formulation.bayes(cal)
        return np.where(at_end, verdict, WAIT)


@dataclass
class AlwaysMounted(Rule):
    """Never abort: every attempt runs to its end and is accepted."""

    name: str = "always_mounted"

    def step(self, k, raw, cal, t, ready, at_end):
        return np.where(at_end, MOUNTED, WAIT)


@dataclass
class AbortAtContact(Rule):
    """Abort with ``verdict`` at the first step after the first contact."""

    verdict: int = 1
    name: str = "abort_at_contact"

    def step(self, k, raw, cal, t, ready, at_end):
        return np.where(ready | at_end, self.verdict, WAIT)


@dataclass
class Scheduled(Rule):
    """Decisions made elsewhere: episode ``i`` commits ``verdicts[i]`` at step ``steps[i]``
    (``steps`` None: at its first step after the first contact)."""

    steps: np.ndarray | None = field(default_factory=lambda: np.zeros(0, np.int64))
    verdicts: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    name: str = "scheduled"

    def step(self, k, raw, cal, t, ready, at_end):
        due = ready if self.steps is None else k >= self.steps
        return np.where(due | at_end, self.verdicts, WAIT)


class Oracle(Scheduled):
    """Commit the true outcome at the first step after the first contact (a lower bound).

    :param labels: (n,) each episode's true class index.
    """

    def __init__(self, labels: np.ndarray, name: str = "oracle") -> None:
        super().__init__(steps=None, verdicts=np.asarray(labels), name=name)

    @property
    def labels(self) -> np.ndarray:
        """Each episode's true class index (the verdicts it commits)."""
        return self.verdicts


class OracleAtEnd(Oracle):
    """Commit the true outcome at the recording's end: a perfect ``full_length``.

    Against :class:`Oracle` it prices what deciding early gains by its timing alone (the
    time and the jam damage of watching every attempt to its end), with no error to
    avoid; against ``full_length`` it prices that model's errors at the end.

    :param labels: (n,) each episode's true class index.
    """

    def __init__(self, labels: np.ndarray, name: str = "oracle_at_end") -> None:
        super().__init__(labels, name)

    def step(self, k, raw, cal, t, ready, at_end):
        return np.where(at_end, self.verdicts, WAIT)


def fit_abort_at_contact(traces: TraceArrays, formulation: Formulation) -> AbortAtContact:
    """The abort verdict ("not mounted" or "jammed") of least mean cost at the first contact."""
    rules = [AbortAtContact(v) for v in (1, 2)]
    return min(rules, key=lambda r: mean_pin_cost(r, traces, formulation))
