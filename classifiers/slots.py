"""Trial slots: how many workers fill one study to exactly its target, each draw seeded by its slot.

A study should hold exactly ``target`` finished trials, whatever the number of worker
processes and machines searching it at once. Every trial that is running, waiting (a
retry queued by the heartbeat) or finished and counted *holds a slot*; slots are numbered
0 .. target - 1. When a trial starts it claims a slot (:func:`claim_slot`):

- trials are numbered by the storage in creation order (the RDB storage locks the study
  row to number them), so a trial sees every lower-numbered one; when ``target`` of those
  already hold slots, the new trial is *surplus*: it is recorded as a pruned trial marked
  ``surplus``, untrained and not counted, and its worker moves on. No two workers can
  overfill a study: the last counted trial saw every other counted trial below it.
- the slot is the smallest one the lower-numbered trials leave free; a retry keeps the
  slot of the trial it replaces (its user attributes are copied).

The configuration of a trial is drawn with a sampler seeded by (study seed, slot,
attempt), ``attempt`` counting the configurations of that slot set aside over the
parameter budget; slot 0's first attempt is the model's default configuration
(:func:`classifiers.models.default_params`), so every study holds one known working point. So a trial's draw does not depend on which worker runs it or on what
failed before: a study interrupted and resumed draws, while it samples at random (TPE's
first 10 trials), the same configurations as one run without a break, and so does a
study searched by several workers.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import optuna
from optuna.trial import FrozenTrial, TrialState

#: User attributes of trials that are kept in the study but do not count towards the target.
UNCOUNTED = ("over_budget", "surplus")

#: User attribute holding a trial's slot.
SLOT = "slot"


def counted(trial: FrozenTrial) -> bool:
    """A finished (complete or pruned) trial that counts towards the target."""
    return trial.state in (TrialState.COMPLETE, TrialState.PRUNED) and not any(
        trial.user_attrs.get(k) for k in UNCOUNTED
    )


def holds_slot(trial: FrozenTrial) -> bool:
    """Counted, running or waiting: the trial fills (or will fill) one of the target's slots."""
    return counted(trial) or trial.state in (TrialState.RUNNING, TrialState.WAITING)


@dataclass(frozen=True)
class SlotState:
    """What a study's trials say about the work left.

    :param finished: counted finished trials.
    :param running: running trials (here or on other workers; a dead worker's until the
        heartbeat fails it).
    :param waiting: queued retries.
    :param target: finished trials the study should hold.
    """

    finished: int
    running: int
    waiting: int
    target: int

    @property
    def free(self) -> int:
        """Slots nobody holds: trials a worker may start now."""
        return self.target - self.finished - self.running - self.waiting

    @property
    def complete(self) -> bool:
        """The study holds its target."""
        return self.finished >= self.target

    @property
    def startable(self) -> bool:
        """A worker has something to run: a free slot or a queued retry."""
        return not self.complete and (self.free > 0 or self.waiting > 0)


def slot_state(trials: Sequence[FrozenTrial], target: int) -> SlotState:
    """Count a study's trials (:class:`SlotState`)."""
    return SlotState(
        sum(counted(t) for t in trials),
        sum(t.state == TrialState.RUNNING for t in trials),
        sum(t.state == TrialState.WAITING for t in trials),
        target,
    )


class Surplus(Exception):
    """The study's slots were all held when the trial started."""


def claim_slot(
    trials: Sequence[FrozenTrial], number: int, target: int, inherited: int | None
) -> int:
    """The slot of trial ``number``, given the study's trials (see the module's docstring).

    :param trials: the study's trials (the claiming one may be among them).
    :param number: the claiming trial's number.
    :param target: finished trials the study should hold.
    :param inherited: the slot recorded on the trial already (a retry's), or None.
    :raises Surplus: when ``target`` lower-numbered trials hold slots.
    """
    lower = sorted(
        (t for t in trials if t.number < number and holds_slot(t)), key=lambda t: t.number
    )
    if len(lower) >= target:
        raise Surplus(f"all {target} slots held by trials below {number}")
    taken: set[int] = set()
    for t in lower:  # a lower trial that has not recorded its slot yet takes the first free one
        slot = t.user_attrs.get(SLOT)
        taken.add(slot if slot is not None and slot not in taken else _first_free(taken))
    if inherited is not None and inherited not in taken:
        return inherited
    return _first_free(taken)


def _first_free(taken: set[int]) -> int:
    return next(i for i in range(len(taken) + 1) if i not in taken)


def attempt(trials: Sequence[FrozenTrial], number: int, slot: int) -> int:
    """Configurations of ``slot`` set aside over the parameter budget before trial ``number``."""
    return sum(
        t.number < number
        and t.user_attrs.get(SLOT) == slot
        and bool(t.user_attrs.get("over_budget"))
        for t in trials
    )


#: Counted trials TPE draws at random before it models the study (Optuna's default).
TPE_STARTUP = 10


def uncounted(trials: Sequence[FrozenTrial]) -> int:
    """Finished trials kept in the study that do not count (over the budget, surplus)."""
    return sum(
        t.state in (TrialState.COMPLETE, TrialState.PRUNED) and not counted(t) for t in trials
    )


def slot_sampler(
    seed: int, slot: int, attempt: int, defaults: dict[str, Any] | None = None, skipped: int = 0
) -> optuna.samplers.BaseSampler:
    """The sampler that draws the configuration of one slot's attempt.

    :param defaults: the model's default configuration: slot 0's first attempt takes it
        (every parameter it names), so each study starts from a known working configuration
        instead of a random draw that may be degenerate (a 1-unit layer predicts one class).
    :param skipped: the study's :func:`uncounted` trials. TPE counts every finished trial
        towards its :data:`TPE_STARTUP` random draws, these too; without them a tight budget
        would end the random start early, and the draws of the first slots would depend on
        the history, so on the order the workers finish in.
    """
    entropy = np.random.SeedSequence([seed, slot, attempt]).generate_state(1)[0]
    sampler = optuna.samplers.TPESampler(seed=int(entropy), n_startup_trials=TPE_STARTUP + skipped)
    if defaults and slot == 0 and attempt == 0:
        with warnings.catch_warnings():  # stable since Optuna 2.4, still flagged experimental
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            return optuna.samplers.PartialFixedSampler(defaults, sampler)
    return sampler
