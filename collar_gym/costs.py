"""The task's costs: what each verdict on each true outcome costs the production line.

Shared by the environment's reward (:mod:`collar_gym.envs`) and by the classifiers'
evaluation, so both speak of the same cost. Units are arbitrary "rework units"; only
their ratios matter.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from collar_gym.data.episode import CLASSES


def _default_matrix() -> np.ndarray:
    # rows: true outcome; columns: verdict; both in CLASSES order (mounted, not_mounted, jammed)
    return np.array(
        [
            # a false alarm on a good assembly: the collar is scrapped and the whole cycle
            # repeated (the cheapest error, but dear enough that aborting everything never pays)
            [0.0, 2.0, 2.0],
            # a failed mount passed as "mounted": found only at inspection, rework off the line
            [5.0, 0.0, 0.5],
            # a jam passed as "mounted": damaged pin in the structure (worst); called
            # "not mounted", the robot retries on a cross-threaded pin (wrong recovery)
            [10.0, 3.0, 0.0],
        ]
    )


@dataclass(frozen=True)
class TaskCosts:
    """Cost matrix and time costs of one screwing attempt.

    :param matrix: (3, 3) cost of a verdict (column) for a true outcome (row), classes in
        :data:`~collar_gym.data.CLASSES` order. The defaults keep the paper's priorities:
        jam called mounted (10) > failed mount called mounted (5) > jam called not mounted
        (3, the wrong recovery) > false alarm on a good assembly (2). A jam called "not
        mounted" or a failed mount called "jammed" still aborts, so they cost little. A false
        alarm costs 2, not less: it scraps a collar and repeats a cycle of about a minute, and
        at 1 a line that aborts every attempt at first contact would cost less than one that
        trusts a good classifier (the base rates make "always abort" cost about 0.75).
    :param time_cost: cost per second of waiting: the line's cycle time. 0.005 per second
        makes a whole 60 s recording cost 0.3, under a sixth of a false alarm, so waiting is
        cheap against a wrong verdict but never free.
    :param damage_cost: cost per second of screwing on after a jam's onset: torque on a
        cross-threaded pin galls the thread. 0.1 per second makes 20 s of screwing on a
        jam cost as much as a false alarm.
    """

    matrix: np.ndarray = field(default_factory=_default_matrix)
    time_cost: float = 0.005
    damage_cost: float = 0.1

    def __post_init__(self) -> None:
        m = np.asarray(self.matrix, dtype=np.float64)
        if m.shape != (len(CLASSES), len(CLASSES)):
            raise ValueError(f"cost matrix must be {len(CLASSES)}x{len(CLASSES)}, got {m.shape}")
        if not np.all(np.isfinite(m)) or np.any(m < 0):
            raise ValueError("cost matrix entries must be finite and non-negative")
        if self.time_cost < 0 or self.damage_cost < 0:
            raise ValueError("time_cost and damage_cost must be non-negative")
        object.__setattr__(self, "matrix", m)

    def expected_cost(self, y_true: np.ndarray, y_pred: np.ndarray) -> float:
        """Mean verdict cost over labelled predictions (no time terms)."""
        y_true = np.asarray(y_true, dtype=np.int64)
        y_pred = np.asarray(y_pred, dtype=np.int64)
        return float(self.matrix[y_true, y_pred].mean()) if len(y_true) else 0.0


DEFAULT_COSTS = TaskCosts()
