"""Commit when deciding now is expected to cost less than waiting (the "Economy" rule).

At each step, with calibrated probabilities ``p`` and the cost matrix ``M``:

- **deciding now** costs ``C_now = min_v sum_y p_y M[y, v]``, committing the Bayes
  verdict ``v``;
- **waiting** ``h`` more steps costs ``C_wait(h) = F(t, h | g)``, measured on validation
  traces (:class:`WaitingCost`): over the validation episodes that, at the same elapsed
  time (2 s bins), were in the same belief group ``g`` (top class × top-probability bin),
  the mean of what deciding ``h`` steps later actually cost them: the cost of the Bayes
  verdict given then (the last step's for episodes that ended first), the time cost of the
  seconds waited and, for jams, the damage cost of the seconds screwed past the jam's onset
  in that interval. Cells with few episodes are shrunk towards the mean over all groups of
  their time bin.

The policy commits when ``C_now <= min_h C_wait(h)`` over horizons from 0.3 s to beyond the
end of a recording, so "wait for the end" is always one of the options weighed
(Dachraoui et al.'s Economy-γ, with an empirical estimate of the future cost), and only on
a belief that rests on evidence (:meth:`~agents.common.belief.Belief.ready`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from agents.common.belief import Belief, bayes_verdict
from agents.common.env_access import is_last_step
from agents.common.policies import WAIT, VerdictPolicy, verdict_action
from agents.common.stream import StreamState
from agents.stopping.cost_aware import CONFIDENCE_EDGES, HORIZONS_S, belief_group
from agents.traces import BeliefTrace
from collar_gym.costs import DEFAULT_COSTS, TaskCosts


@dataclass
class WaitingCost:
    """The expected cost of deciding later, measured on validation traces.

    :param table: (time bins, groups, horizons) expected cost of deciding that many steps
        later: verdict cost then, plus the time and damage costs of the wait.
    :param horizons: look-ahead horizons in steps.
    :param step_seconds: seconds per environment step.
    :param time_bin: seconds per time bin.
    :param costs: the task's costs.
    """

    table: np.ndarray
    horizons: np.ndarray
    step_seconds: float
    time_bin: float
    costs: TaskCosts

    #: The belief groups, as the pin-level rule forms them.
    group = staticmethod(belief_group)

    @classmethod
    def from_traces(
        cls,
        traces: Sequence[BeliefTrace],
        calibrate: Callable[[np.ndarray], np.ndarray] | None = None,
        costs: TaskCosts = DEFAULT_COSTS,
        time_bin: float = 2.0,
        shrinkage: float = 5.0,
    ) -> WaitingCost:
        """Measure the table on validation traces.

        :param traces: belief traces of validation episodes.
        :param calibrate: the calibration applied to the traces' probabilities
            (:meth:`Belief.calibrate <agents.common.belief.Belief.calibrate>`; None: none).
        :param costs: the task's costs.
        :param time_bin: seconds per elapsed-time bin.
        :param shrinkage: pseudo-count of the all-groups mean mixed into each cell.
        """
        if not traces:
            raise ValueError("the waiting cost needs at least one validation trace")
        steps = [np.diff(t.times) for t in traces if len(t.times) > 1]
        step_seconds = float(np.median(np.concatenate(steps))) if steps else 1.0
        horizons = np.unique(
            np.maximum(1, np.round(np.array(HORIZONS_S) / step_seconds)).astype(int)
        )
        n_bins = int(max(t.times[-1] for t in traces) // time_bin) + 1
        n_groups = 3 * (len(CONFIDENCE_EDGES) + 1)
        sums = np.zeros((n_bins, n_groups, len(horizons)))
        counts = np.zeros((n_bins, n_groups, 1))
        for trace in traces:
            proba = trace.proba if calibrate is None else calibrate(trace.proba)
            verdicts, _ = bayes_verdict(proba, costs)
            realised = costs.matrix[trace.label, verdicts]  # cost of deciding at each step
            k = np.arange(len(realised))
            then = np.minimum(k[:, None] + horizons[None, :], len(realised) - 1)
            waited = trace.times[then] - trace.times[:, None]
            later = realised[then] + costs.time_cost * waited
            if trace.onset is not None:  # seconds screwed past the onset while waiting
                past = np.maximum(trace.times - trace.onset, 0.0)
                later += costs.damage_cost * (past[then] - past[:, None])
            bins = (trace.times // time_bin).astype(int)
            groups = cls.group(proba)
            np.add.at(sums, (bins, groups), later)
            np.add.at(counts, (bins, groups), 1.0)
        pooled = sums.sum(axis=1, keepdims=True) / np.maximum(
            counts.sum(axis=1, keepdims=True), 1.0
        )
        # empty time bins (no validation episode that long) borrow the last filled one
        filled = counts.sum(axis=(1, 2)) > 0
        last = np.maximum.accumulate(np.where(filled, np.arange(n_bins), 0))
        pooled = pooled[last]
        weight = counts + shrinkage
        table = np.where(
            weight > 0, (sums + shrinkage * pooled) / np.maximum(weight, 1e-12), pooled
        )
        return cls(table, horizons, step_seconds, time_bin, costs)

    def expected(self, elapsed: float, proba: np.ndarray) -> float:
        """The least expected cost of waiting, over the horizons (see the module docstring).

        :param elapsed: seconds seen so far.
        :param proba: (3,) calibrated probabilities now.
        """
        b = min(int(elapsed // self.time_bin), len(self.table) - 1)
        return float(self.table[b, int(self.group(proba))].min())


class CostAwarePolicy(VerdictPolicy):
    """Commit the Bayes verdict when its expected cost is no more than that of waiting.

    :param belief: the classifier's calibrated belief.
    :param waiting: the expected cost of waiting, fitted on validation traces.
    :param decide_at_end: commit the Bayes verdict at the recording's last step.
    :param env: the environment it acts on (see :class:`VerdictPolicy`).
    """

    name = "cost_aware"

    def __init__(
        self, belief: Belief, waiting: WaitingCost, decide_at_end: bool = True, env=None
    ) -> None:
        self.belief = belief
        self.waiting = waiting
        self.decide_at_end = decide_at_end
        super().__init__(env)

    def act(self, state: StreamState, new_rows: np.ndarray, elapsed: float, index: int) -> int:
        last = self.env is not None and is_last_step(self.env, index)
        proba = self.belief.final(state) if last else self.belief(state)
        verdict, now = bayes_verdict(proba, self.waiting.costs)
        if self.belief.ready(state) and now <= self.waiting.expected(elapsed, proba):
            return verdict_action(int(verdict))
        if self.decide_at_end and last:
            return verdict_action(int(verdict))
        return WAIT
