"""How a stopping decision is charged: the pin level or a single attempt (:class:`Formulation`)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from agents.trace_arrays import TraceArrays
from collar_gym.costs import DEFAULT_LINE_COSTS, MOUNTED, LineCosts
from collar_gym.envs.collar_screw_line import retry_plan


@dataclass(frozen=True)
class PinPlay:
    """What a play of pins gave, per pin (pin ``i`` starts with attempt ``i``).

    :param costs: (N,) the pin's cost.
    :param attempts: (N,) the attempts made on it.
    :param manual_rework: (N,) bools: every attempt was aborted, an operator mounted it.
    """

    costs: np.ndarray
    attempts: np.ndarray
    manual_rework: np.ndarray


@dataclass(frozen=True)
class Formulation:
    """How decisions are charged: ``"pin"`` or ``"single"`` (see the module docstring).

    :param name: ``"pin"`` or ``"single"``.
    :param line: the line's constants.
    :param retry_value: the price of the attempt an abort needs, in the Bayes verdict and
        (pin level) in the realised cost of a decision.
    """

    name: str = "pin"
    line: LineCosts = DEFAULT_LINE_COSTS
    retry_value: float = DEFAULT_LINE_COSTS.retry_value

    def __post_init__(self) -> None:
        if self.name not in ("pin", "single"):
            raise ValueError(f"unknown formulation {self.name!r}: expected 'pin' or 'single'")

    @cached_property  # read at every step of a batched play
    def matrix(self) -> np.ndarray:
        """The single-attempt matrix with the retry priced at :attr:`retry_value`."""
        return LineCosts(
            **{**self.line.__dict__, "retry_value": self.retry_value}
        ).single_attempt_matrix()

    def bayes(self, proba: np.ndarray) -> np.ndarray:
        """The verdict of least expected cost under (..., 3) probabilities."""
        return np.argmin(proba @ self.matrix, axis=-1)

    def attempt_costs(
        self, traces: TraceArrays, verdicts: np.ndarray, times: np.ndarray
    ) -> np.ndarray:
        """Each attempt's own cost: pin level without the retry, or CollarScrew-v0's reward."""
        if self.name == "pin":
            terms = self.line.attempt_costs(
                traces.labels, verdicts, times, traces.duration, traces.onset
            )
            return sum(terms.values())
        past = np.where(
            np.isnan(traces.onset), 0.0, np.maximum(0.0, times - np.nan_to_num(traces.onset))
        )
        matrix = self.line.single_attempt_matrix()
        return (
            matrix[traces.labels, verdicts]
            + self.line.time_cost * times
            + self.line.damage_cost * past
        )

    def realised(self, traces: TraceArrays, verdicts: np.ndarray, times: np.ndarray) -> np.ndarray:
        """What a decision costs in the rule's view: its own cost plus, for an abort at the
        pin level, the retry's value."""
        cost = self.attempt_costs(traces, verdicts, times)
        if self.name == "pin":
            cost = cost + np.where(verdicts != MOUNTED, self.retry_value, 0.0)
        return cost

    def pin_costs(
        self, traces: TraceArrays, verdicts: np.ndarray, times: np.ndarray, plan: np.ndarray
    ) -> np.ndarray:
        """Per pin, the cost of :meth:`pin_play`."""
        return self.pin_play(traces, verdicts, times, plan).costs

    def pin_play(
        self, traces: TraceArrays, verdicts: np.ndarray, times: np.ndarray, plan: np.ndarray
    ) -> PinPlay:
        """The pins played from per-attempt decisions: pin ``i`` starts with attempt ``i``
        and retries with ``plan[i]`` (positions).

        Attempts are added until one is accepted or ``max_aborts`` are aborted (then the
        manual rework). The same decisions per attempt as the environment would reach for
        a policy that decides on an attempt as it does on its first.
        """
        own = self.attempt_costs(traces, verdicts, times)
        abort = verdicts != MOUNTED
        sequence = np.concatenate([np.arange(len(traces))[:, None], plan], axis=1)
        total = np.zeros(len(traces))
        attempts = np.zeros(len(traces), np.int64)
        going = np.ones(len(traces), bool)
        for j in range(self.line.max_aborts):
            a = sequence[:, j]
            total += np.where(going, own[a], 0.0)
            attempts += going
            going &= abort[a]
        total += np.where(going, self.line.manual_rework_cost, 0.0)
        return PinPlay(costs=total, attempts=attempts, manual_rework=going)


def retry_positions(
    traces: TraceArrays, seed: int, line: LineCosts = DEFAULT_LINE_COSTS
) -> np.ndarray:
    """:func:`~collar_gym.envs.retry_plan` as positions in ``traces``: (N, max_aborts - 1)."""
    where = {eid: i for i, eid in enumerate(traces.ids)}
    plan = retry_plan(traces.ids, seed, line.max_aborts)
    return np.array([[where[e] for e in row] for row in plan], dtype=np.int64).reshape(
        len(traces), line.max_aborts - 1
    )


def realised_grid(traces: TraceArrays, formulation: Formulation) -> np.ndarray:
    """(N, S) realised cost of committing the Bayes verdict at each step."""
    n, s = traces.raw.shape[:2]
    verdict = formulation.bayes(traces.cal)
    out = np.empty((n, s))
    for k in range(s):
        out[:, k] = formulation.realised(traces, verdict[:, k], traces.times[:, k])
    return out
