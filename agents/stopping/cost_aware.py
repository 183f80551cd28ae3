"""The cost-aware rule: commit when the measured cost of committing now is at most that of waiting.

Dachraoui et al.'s Economy rule with both sides measured on the fitting traces: per time
bin and belief group (top class x confidence bin), the mean realised cost of committing now
against the least mean realised cost of committing ``h`` steps later.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from agents.stopping.formulation import Formulation, realised_grid
from agents.stopping.rule import WAIT, Rule
from agents.trace_arrays import TraceArrays

#: Cost-aware look-ahead horizons (s), belief groups' confidence edges, time bin (s).
HORIZONS_S: tuple[float, ...] = (0.3, 1.0, 2.0, 4.0, 8.0, 15.0, 30.0, 45.0, 60.0, 90.0)
CONFIDENCE_EDGES: tuple[float, ...] = (0.6, 0.8, 0.95)
TIME_BIN = 2.0


def belief_group(proba: np.ndarray) -> np.ndarray:
    """Belief group of (..., 3) probabilities: top class x confidence bin."""
    proba = np.asarray(proba)
    conf = np.searchsorted(CONFIDENCE_EDGES, proba.max(-1), side="right")
    return proba.argmax(-1) * (len(CONFIDENCE_EDGES) + 1) + conf


@dataclass
class CostAware(Rule):
    """Commit the Bayes verdict when its measured cost is at most that of waiting.

    :param now: (bins, groups) mean realised cost of committing now.
    :param later: (bins, groups) least mean realised cost of committing later.
    """

    formulation: Formulation = field(default_factory=Formulation)
    now: np.ndarray = field(default_factory=lambda: np.zeros((1, 1)))
    later: np.ndarray = field(default_factory=lambda: np.zeros((1, 1)))
    name: str = "cost_aware"

    def step(self, k, raw, cal, t, ready, at_end):
        b = np.minimum((t // TIME_BIN).astype(np.int64), len(self.now) - 1)
        g = belief_group(cal)
        verdict = self.formulation.bayes(cal)
        commit = (ready & (self.now[b, g] <= self.later[b, g])) | at_end
        return np.where(commit, verdict, WAIT)


def fit_cost_aware(
    traces: TraceArrays, formulation: Formulation, shrinkage: float = 5.0
) -> CostAware:
    """Measure the cost-aware rule's two tables on ``traces`` (see the module docstring).

    :param traces: the fitting traces.
    :param formulation: how a decision is charged.
    :param shrinkage: pseudo-count of the time bin's mean over all groups mixed into each cell.
    :raises ValueError: when no episode has a step after its first contact.
    """
    realised = realised_grid(traces, formulation)
    n, s = realised.shape
    # every episode's steps, as the one-at-a-time policy's table measures them: the first
    # episode alone may have a single step (no spacing to measure)
    spacing = np.diff(traces.times, axis=1)[np.arange(1, s)[None, :] <= traces.last[:, None]]
    step_s = float(np.median(spacing)) if spacing.size else 1.0
    horizons = np.unique(np.maximum(1, np.round(np.array(HORIZONS_S) / step_s)).astype(int))
    n_bins = int(traces.times.max() // TIME_BIN) + 1
    n_groups = 3 * (len(CONFIDENCE_EDGES) + 1)
    sums_now = np.zeros((n_bins, n_groups))
    sums_later = np.zeros((n_bins, n_groups, len(horizons)))
    counts = np.zeros((n_bins, n_groups))
    for i in range(n):
        k = np.arange(traces.last[i] + 1)
        k = k[traces.ready[i, k]]
        if not len(k):
            continue
        then = np.minimum(k[:, None] + horizons[None, :], traces.last[i])
        b = (traces.times[i, k] // TIME_BIN).astype(int)
        g = belief_group(traces.cal[i, k])
        np.add.at(sums_now, (b, g), realised[i, k])
        np.add.at(sums_later, (b, g), realised[i][then])
        np.add.at(counts, (b, g), 1.0)
    total = counts.sum(axis=1, keepdims=True)
    pooled_now = sums_now.sum(axis=1, keepdims=True) / np.maximum(total, 1.0)
    pooled_later = sums_later.sum(axis=1, keepdims=True) / np.maximum(total, 1.0)[..., None]
    filled = total[:, 0] > 0
    if not filled.any():
        raise ValueError(
            f"fit_cost_aware: none of the {n} fitting episodes has a step after its first "
            "contact, so there is no cost of committing to measure"
        )
    # a time bin no fitting episode reached borrows the nearest filled one before it, and
    # the bins before the first filled one borrow that one: an empty bin's zeros would
    # make "now" (0) at most "later" (0) and commit at once
    fill = np.maximum.accumulate(np.where(filled, np.arange(n_bins), -1))
    fill = np.where(fill < 0, np.argmax(filled), fill)
    pooled_now, pooled_later = pooled_now[fill], pooled_later[fill]
    now = (sums_now + shrinkage * pooled_now) / (counts + shrinkage)
    later = (sums_later + shrinkage * pooled_later) / (counts + shrinkage)[..., None]
    return CostAware(formulation, now, later.min(axis=2))
