"""The threshold rule: the top calibrated class held at >= ``threshold`` for ``k`` steps."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from agents.stopping.formulation import Formulation
from agents.stopping.rule import WAIT, Rule, mean_pin_cost
from agents.trace_arrays import TraceArrays

#: The (threshold, k) grid of the sweep.
THRESHOLDS: tuple[float, ...] = (0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.98, 0.99, 0.995)
KS: tuple[int, ...] = (1, 2, 3, 5)


@dataclass
class Threshold(Rule):
    """Commit the top calibrated class once it has held >= ``threshold`` for ``k`` steps."""

    formulation: Formulation = field(default_factory=Formulation)
    threshold: float = 0.9
    k: int = 3
    name: str = "threshold"

    def reset(self, n):
        self._top = np.full(n, -1)
        self._run = np.zeros(n, np.int64)

    def clear(self, rows):
        self._top[rows], self._run[rows] = -1, 0

    def step(self, k, raw, cal, t, ready, at_end):
        top = cal.argmax(-1)
        high = cal.max(-1) >= self.threshold
        self._run = np.where(high & (top == self._top), self._run + 1, high.astype(np.int64))
        self._top = top
        commit = ready & (self._run >= self.k)
        out = np.where(commit, top, WAIT)
        late = at_end & ~commit  # the Bayes verdict only where the recording ends undecided
        out[late] = self.formulation.bayes(cal[late])
        return out


def fit_threshold(traces: TraceArrays, formulation: Formulation) -> tuple[Threshold, list[dict]]:
    """The (threshold, k) of least mean cost on ``traces``, and every pair's cost."""
    search = []
    for threshold in THRESHOLDS:
        for k in KS:
            rule = Threshold(formulation, threshold, k)
            search.append({"threshold": threshold, "k": k,
                           "mean_cost": mean_pin_cost(rule, traces, formulation)})  # fmt: skip
    best = min(search, key=lambda r: (r["mean_cost"], -r["threshold"]))
    return Threshold(formulation, best["threshold"], best["k"]), search
