"""The stopping rule interface (:class:`Rule`) and its play over belief traces."""

from __future__ import annotations

import numpy as np

from agents.stopping.formulation import Formulation
from agents.trace_arrays import TraceArrays

#: "Keep watching".
WAIT = -1


class Rule:
    """A stopping rule over many episodes at once (see the module docstring)."""

    name: str = "rule"

    def reset(self, n: int) -> None:
        """Start ``n`` episodes."""

    def clear(self, rows: np.ndarray) -> None:
        """Restart the episodes of the boolean mask ``rows`` (a new attempt)."""

    def step(
        self, k: np.ndarray, raw: np.ndarray, cal: np.ndarray, t: np.ndarray,
        ready: np.ndarray, at_end: np.ndarray,
    ) -> np.ndarray:  # fmt: skip
        """Verdicts (n,) or :data:`WAIT` at step ``k`` (n,) of each episode.

        :param raw: (n, 3) the model's probabilities; ``cal``: calibrated.
        :param t: (n,) elapsed seconds; ``ready``: first contact seen; ``at_end``: last sample.
        """
        raise NotImplementedError


def decide(rule: Rule, traces: TraceArrays) -> tuple[np.ndarray, np.ndarray]:
    """Play ``rule`` on every episode: (decision step, verdict) per episode."""
    n, s = traces.raw.shape[:2]
    rule.reset(n)
    steps = np.full(n, -1)
    verdicts = np.zeros(n, np.int64)
    for k in range(s):
        going = steps < 0
        if not going.any():
            break
        out = rule.step(
            np.full(n, k), traces.raw[:, k], traces.cal[:, k], traces.times[:, k],
            traces.ready[:, k], k >= traces.last,
        )  # fmt: skip
        new = going & (out != WAIT)
        steps[new], verdicts[new] = k, out[new]
    return steps, verdicts


def decision_times(traces: TraceArrays, steps: np.ndarray) -> np.ndarray:
    """Elapsed seconds of each episode's decision step."""
    return traces.times[np.arange(len(traces)), steps]


def mean_pin_cost(rule: Rule, traces: TraceArrays, formulation: Formulation) -> float:
    """The rule's mean cost on ``traces``: per pin, the retries integrated out (pin level;
    :meth:`Formulation.expected_pins`), or per attempt (single)."""
    steps, verdicts = decide(rule, traces)
    times = decision_times(traces, steps)
    if formulation.name == "pin":
        return float(formulation.expected_pins(traces, verdicts, times).costs.mean())
    return float(formulation.attempt_costs(traces, verdicts, times).mean())
