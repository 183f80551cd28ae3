"""The task's costs: one model of what a screwing attempt and a pin cost the production line.

:class:`LineCosts` holds the constants, in arbitrary "rework units" (only ratios matter):
the cycle time, the collar every attempt uses, what each abort procedure costs on each
true outcome, the defect cost of an attempt accepted wrongly, the damage of screwing on
a jam, and the manual rework of a pin after ``max_aborts`` aborted attempts. From them:

- the **pin-level** cost (:meth:`LineCosts.attempt_cost`, what ``CollarScrewLine-v0``
  charges): an abort is followed by a fresh attempt on the same pin, each attempt paying
  its time and a collar, until one is accepted or the pin goes to manual rework;
- the **single-attempt** matrix (:meth:`LineCosts.single_attempt_matrix`, what
  ``CollarScrew-v0`` and the classifiers' evaluation charge through :class:`TaskCosts`):
  each verdict's cost minus the right verdict's cost, with the attempt an abort needs
  priced at a fixed ``retry_value``. The README derives it step by step.

Shared by the environments' rewards (:mod:`collar_gym.envs`), the classifiers'
evaluation and the agents, so all speak of the same cost.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from collar_gym.data.episode import CLASSES
from collar_gym.data.value_checks import real_number

MOUNTED, NOT_MOUNTED, JAMMED = 0, 1, 2


@dataclass(frozen=True)
class LineCosts:
    """The constants of the line's economics (see the module docstring).

    Verdicts are actions of the robot: "mounted" accepts the attempt (the screwing program
    runs to its end), "not mounted" aborts by backing the collar off, "jammed" aborts by the
    jam procedure (the collar is cut off and the pin inspected). Either abort is followed by
    a fresh attempt on the same pin.

    :param time_cost: cost per second of an attempt (the line's cycle time). An accepted
        attempt runs to its end, so it pays its whole duration; an aborted one pays up to
        the abort.
    :param collar_cost: the collar each attempt uses (an aborted one is scrapped).
    :param backoff_cost: backing a seated (mounted) collar off; a loose one (not mounted)
        lifts off for free.
    :param wrong_recovery_cost: backing off a jammed collar: it does not come off, the
        robot retries on a cross-threaded pin and the collar is removed by hand later.
    :param jam_removal_cost: the jam procedure (cut the collar off, inspect the pin),
        whatever the true outcome.
    :param accepted_failure_cost: a failed mount accepted as mounted: found at
        inspection, reworked off the line.
    :param accepted_jam_cost: a jam accepted as mounted: a damaged pin in the structure.
    :param damage_cost: cost per second screwed past a jam's onset (galling the thread):
        up to the abort, or to the end of an accepted attempt.
    :param max_aborts: aborted attempts after which the pin goes to manual rework.
    :param manual_rework_cost: an operator mounting the pin's collar by hand.
    :param retry_value: the single-attempt formulation's price of the fresh attempt an
        abort needs (its collar, its cycle, the chance that it fails too); the pin-level
        formulation charges that attempt for what it really costs instead.
    """

    time_cost: float = 0.005
    collar_cost: float = 0.5
    backoff_cost: float = 0.5
    wrong_recovery_cost: float = 3.5
    jam_removal_cost: float = 0.5
    accepted_failure_cost: float = 6.5
    accepted_jam_cost: float = 12.0
    damage_cost: float = 0.1
    max_aborts: int = 3
    manual_rework_cost: float = 8.0
    retry_value: float = 1.5

    def __post_init__(self) -> None:
        for name, value in list(self.__dict__.items()):
            if not real_number(value) or value < 0:
                raise ValueError(
                    f"LineCosts.{name} must be finite and non-negative (a number, not a bool), "
                    f"got {value!r}"
                )
            if name != "max_aborts":
                object.__setattr__(self, name, float(value))
        if int(self.max_aborts) != self.max_aborts or self.max_aborts < 1:
            raise ValueError(
                f"LineCosts.max_aborts must be a positive integer, got {self.max_aborts!r}"
            )
        object.__setattr__(self, "max_aborts", int(self.max_aborts))

    def abort_cost(self) -> np.ndarray:
        """(3, 3) cost of each abort procedure (column) on each true outcome (row), collar excluded.

        Column 0 ("mounted", no abort) is zero; the defect costs of accepting are in
        :meth:`accept_cost`.
        """
        m = np.zeros((len(CLASSES), len(CLASSES)))
        m[:, JAMMED] = self.jam_removal_cost
        m[MOUNTED, NOT_MOUNTED] = self.backoff_cost
        m[JAMMED, NOT_MOUNTED] = self.wrong_recovery_cost
        return m

    def accept_cost(self) -> np.ndarray:
        """(3,) defect cost of accepting an attempt of each true outcome."""
        return np.array([0.0, self.accepted_failure_cost, self.accepted_jam_cost])

    def verdict_cost(self) -> np.ndarray:
        """(3, 3) what a verdict (column) costs on a true outcome (row), beside time and damage:
        the defect cost of an accept, or the abort procedure plus ``retry_value`` for the
        attempt it makes necessary (the collar, paid by every verdict, is left out)."""
        m = self.abort_cost() + self.retry_value
        m[:, MOUNTED] = self.accept_cost()
        return m

    def single_attempt_matrix(self) -> np.ndarray:
        """The single-attempt cost matrix: each verdict's cost minus the right verdict's.

        With the defaults this is ``[[0, 2, 2], [5, 0, 0.5], [10, 3, 0]]``, the matrix
        ``CollarScrew-v0`` has always used (the README shows the arithmetic).
        """
        m = self.verdict_cost()
        return m - np.diag(m)[:, None]

    def attempt_cost(
        self,
        label: int,
        verdict: int,
        decision_time: float,
        duration: float,
        onset: float | None,
    ) -> dict[str, float]:
        """The pin-level cost terms of one attempt (no retry value: the next attempt pays its own).

        :param label: the true class index.
        :param verdict: the verdict's class index (0 accepts; 1 and 2 abort).
        :param decision_time: seconds from the recording's start to the verdict.
        :param duration: seconds of the whole recording (an accepted attempt runs to it).
        :param onset: the jam's onset in the same clock, when known.
        :return: ``cost_time``, ``cost_collar``, ``cost_abort`` (the procedure),
            ``cost_defect`` (an accepted failure), ``cost_damage``.
        """
        terms = self.attempt_costs(
            np.array([label]), np.array([verdict]), np.array([decision_time]),
            np.array([duration]), np.array([np.nan if onset is None else onset]),
        )  # fmt: skip
        return {k: float(v[0]) for k, v in terms.items()}

    def attempt_costs(
        self,
        labels: np.ndarray,
        verdicts: np.ndarray,
        decision_times: np.ndarray,
        durations: np.ndarray,
        onsets: np.ndarray,
    ) -> dict[str, np.ndarray]:
        """:meth:`attempt_cost` of many attempts at once (``onsets`` NaN where there is none)."""
        labels, verdicts = np.asarray(labels, np.int64), np.asarray(verdicts, np.int64)
        accept = verdicts == MOUNTED
        end = np.where(accept, durations, np.minimum(decision_times, durations))
        past = np.where(np.isnan(onsets), 0.0, np.maximum(0.0, end - onsets))
        return {
            "cost_time": self.time_cost * end,
            "cost_collar": np.full(len(labels), self.collar_cost),
            "cost_abort": np.where(accept, 0.0, self.abort_cost()[labels, verdicts]),
            "cost_defect": np.where(accept, self.accept_cost()[labels], 0.0),
            "cost_damage": self.damage_cost * past,
        }


#: The project's line economics.
DEFAULT_LINE_COSTS = LineCosts()


@dataclass(frozen=True, eq=False)
class TaskCosts:
    """Cost matrix and time costs of one screwing attempt (the single-attempt formulation).

    :param matrix: (3, 3) cost of a verdict (column) for a true outcome (row), classes in
        :data:`~collar_gym.data.CLASSES` order. The default is
        :meth:`LineCosts.single_attempt_matrix` of :data:`DEFAULT_LINE_COSTS`: jam called
        mounted 10 > failed mount called mounted 5 > jam called not mounted 3 (the wrong
        recovery) > false alarm on a good assembly 2 (backing a good collar off, 0.5, and
        the fresh attempt, 1.5) > failed mount called jammed 0.5 (a needless jam procedure).
        A false alarm costs 2, not less: at 1 a line that aborts every attempt at first
        contact would cost less than one that trusts a good classifier (the pin-level
        formulation, ``CollarScrewLine-v0``, makes that policy poor by construction: it
        never mounts a pin). Stored as a read-only float64 copy: the costs are frozen, and
        changing the array given (or :data:`DEFAULT_COSTS`'s) cannot change them.
    :param time_cost: cost per second of waiting: the line's cycle time. 0.005 per second
        makes a whole 60 s recording cost 0.3, under a sixth of a false alarm, so waiting is
        cheap against a wrong verdict but never free.
    :param damage_cost: cost per second of screwing on after a jam's onset: torque on a
        cross-threaded pin galls the thread. 0.1 per second makes 20 s of screwing on a
        jam cost as much as a false alarm.
    """

    matrix: np.ndarray = field(default_factory=DEFAULT_LINE_COSTS.single_attempt_matrix)
    time_cost: float = DEFAULT_LINE_COSTS.time_cost
    damage_cost: float = DEFAULT_LINE_COSTS.damage_cost

    def __post_init__(self) -> None:
        try:
            m = np.array(self.matrix, dtype=np.float64)  # a copy, made read-only below
        except (TypeError, ValueError) as error:
            raise ValueError(
                f"TaskCosts.matrix must be a {len(CLASSES)}x{len(CLASSES)} array of numbers, "
                f"got {self.matrix!r}"
            ) from error
        if m.shape != (len(CLASSES), len(CLASSES)):
            raise ValueError(f"cost matrix must be {len(CLASSES)}x{len(CLASSES)}, got {m.shape}")
        if not np.all(np.isfinite(m)) or np.any(m < 0):
            raise ValueError("cost matrix entries must be finite and non-negative")
        for name in ("time_cost", "damage_cost"):
            value = getattr(self, name)
            if not real_number(value) or value < 0:
                raise ValueError(
                    f"TaskCosts.{name} must be finite and non-negative (a number, not a bool), "
                    f"got {value!r}"
                )
            object.__setattr__(self, name, float(value))
        m.flags.writeable = False
        object.__setattr__(self, "matrix", m)

    def __eq__(self, other: object) -> bool:
        """Equal costs: the same matrix entries and time weights (the dataclass's own
        comparison would compare the arrays element-wise and fail)."""
        if not isinstance(other, TaskCosts):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def __reduce__(self) -> tuple[type[TaskCosts], tuple[np.ndarray, float, float]]:
        # rebuilt through __post_init__, so a pickled or deep-copied matrix is read-only too
        return TaskCosts, (self.matrix, self.time_cost, self.damage_cost)

    def _key(self) -> tuple[tuple[float, ...], float, float]:
        return tuple(self.matrix.ravel().tolist()), self.time_cost, self.damage_cost

    def expected_cost(self, y_true: np.ndarray, y_pred: np.ndarray) -> float:
        """Mean verdict cost over labelled predictions (no time terms).

        :param y_true: the true class indices, one per prediction.
        :param y_pred: the verdicts' class indices, of the same shape.
        :raises ValueError: when the two shapes differ (a (N, 1) column against (N,) would
            broadcast to N x N pairs).
        """
        y_true = np.asarray(y_true, dtype=np.int64)
        y_pred = np.asarray(y_pred, dtype=np.int64)
        if y_true.shape != y_pred.shape:
            raise ValueError(
                f"y_true and y_pred must have one shape, got {y_true.shape} and {y_pred.shape}"
            )
        return float(self.matrix[y_true, y_pred].mean()) if y_true.size else 0.0


DEFAULT_COSTS = TaskCosts()
