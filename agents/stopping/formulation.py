"""How a stopping decision is charged: the pin level or a single attempt (:class:`Formulation`).

At the pin level an aborted attempt is followed by a retry drawn uniformly from the set
(:func:`~collar_gym.envs.retry_plan`'s draw). :func:`expected_pins` integrates those draws
out exactly: a pin's expected cost is a function of each attempt index's mean own cost and
abort rate, so no retry seed moves a figure, and its interval (the delta method's) is that
of the set's attempts alone. :meth:`Formulation.pin_play` plays one fixed draw, as
``CollarScrewLine-v0`` charges it (tested against the environment).
"""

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
class PinExpectation:
    """The pins' cost with the retry draws integrated out (:func:`expected_pins`).

    :param costs: (N,) per pin, the expected cost plus the pin's influence on it: their
        mean is the expected cost per pin, their t interval the delta method's, and the
        difference of two policies' ``costs`` pairs them pin by pin.
    :param mean_attempts: the expected attempts per pin.
    :param manual_rework_rate: the expected share of pins that go to manual rework.
    """

    costs: np.ndarray
    mean_attempts: float
    manual_rework_rate: float


def expected_pins(own: np.ndarray, aborts: np.ndarray, line: LineCosts) -> PinExpectation:
    """The expected cost of a pin whose first attempt and retries are drawn from the set.

    With ``m[k]``, ``p[k]`` the mean own cost and the abort rate of the attempts played as
    the pin's attempt ``k`` (``K = max_aborts`` of them), the continuation after ``k``
    aborts is ``c[K] = manual_rework_cost`` and ``c[k] = m[k] + p[k] c[k + 1]``, and a pin
    costs ``c[0]`` in expectation. Pin ``i`` contributes its first attempt and, as every
    retry is a uniform draw, the same attempt at every later index: its influence is
    ``sum_k P[k] ((own[k, i] - m[k]) + c[k + 1] (aborts[k, i] - p[k]))`` with ``P[k]`` the
    chance of reaching attempt ``k``.

    :param own: (K, N) or (N,) each attempt's own cost (:meth:`Formulation.attempt_costs`)
        as the pin's attempt ``k``; (N,): the same at every index.
    :param aborts: the same shape, whether it was aborted.
    :param line: the line's constants (``max_aborts``, ``manual_rework_cost``).
    """
    k_max = line.max_aborts
    if np.ndim(own) == 2 and len(own) not in (1, k_max):
        raise ValueError(
            f"own costs of {len(own)} attempt indices: expected 1 or max_aborts = {k_max}"
        )
    own = np.broadcast_to(np.asarray(own, np.float64), (k_max, np.shape(own)[-1]))
    aborts = np.broadcast_to(np.asarray(aborts, np.float64), own.shape)
    m, p = own.mean(axis=1), aborts.mean(axis=1)
    cont = np.empty(k_max + 1)
    cont[k_max] = line.manual_rework_cost
    for k in range(k_max - 1, -1, -1):
        cont[k] = m[k] + p[k] * cont[k + 1]
    reach = np.concatenate([[1.0], np.cumprod(p)])
    influence = sum(
        reach[k] * ((own[k] - m[k]) + cont[k + 1] * (aborts[k] - p[k])) for k in range(k_max)
    )
    return PinExpectation(
        costs=cont[0] + influence,
        mean_attempts=float(reach[:k_max].sum()),
        manual_rework_rate=float(reach[k_max]),
    )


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

    def expected_pins(
        self, traces: TraceArrays, verdicts: np.ndarray, times: np.ndarray
    ) -> PinExpectation:
        """:func:`expected_pins` of per-attempt decisions.

        :param verdicts: (N,) each attempt's verdict, the same whatever its index on the
            pin; or (K, N), its verdict as the pin's attempt ``k`` (an agent that reads the
            aborts so far); ``times`` likewise.
        """
        verdicts = np.atleast_2d(verdicts)
        times = np.atleast_2d(times)
        own = np.array(
            [self.attempt_costs(traces, v, t) for v, t in zip(verdicts, times, strict=True)]
        )
        return expected_pins(own, verdicts != MOUNTED, self.line)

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
