"""A classifier as a policy: commit when its top class stays confident.

Probability-threshold early classification (aeon's ``ProbabilityThresholdEarlyClassifier``):
after every step the classifier scores the stream seen so far; when the same class
keeps a (calibrated) probability of at least ``threshold`` for ``k`` consecutive steps,
the policy commits that class; never on a belief that rests on no evidence yet
(:meth:`~agents.common.belief.Belief.ready`: before the first contact the online scorer
returns the training priors). Bound to an environment it can also see the end of the
recording (:mod:`agents.common.env_access`); then it commits the classifier's verdict
on the whole recording (:meth:`~agents.common.belief.Belief.final`) instead of letting the
end count as "mounted".
"""

from __future__ import annotations

import numpy as np

from agents.common.belief import Belief
from agents.common.env_access import is_last_step
from agents.common.policies import WAIT, VerdictPolicy, verdict_action
from agents.common.stream import StreamState


class ThresholdPolicy(VerdictPolicy):
    """Commit the top class once its probability has stayed >= ``threshold`` for ``k`` steps.

    :param belief: the classifier's calibrated belief.
    :param threshold: the probability the top class must reach, in (0, 1].
    :param k: consecutive steps it must hold (the same class throughout).
    :param min_elapsed: seconds before which the policy never commits.
    :param decide_at_end: commit the top class at the recording's last step.
    :param env: the environment it acts on (see :class:`VerdictPolicy`).
    """

    name = "threshold"

    def __init__(
        self,
        belief: Belief,
        threshold: float = 0.9,
        k: int = 3,
        min_elapsed: float = 0.0,
        decide_at_end: bool = True,
        env=None,
    ) -> None:
        if not 0.0 < threshold <= 1.0:
            raise ValueError(f"threshold must be in (0, 1], got {threshold}")
        if k < 1:
            raise ValueError(f"k must be at least 1, got {k}")
        self.belief = belief
        self.threshold = float(threshold)
        self.k = int(k)
        self.min_elapsed = float(min_elapsed)
        self.decide_at_end = decide_at_end
        super().__init__(env)

    def act(self, state: StreamState, new_rows: np.ndarray, elapsed: float, index: int) -> int:
        last = self.env is not None and is_last_step(self.env, index)
        proba = self.belief.final(state) if last else self.belief(state)
        top = int(np.argmax(proba))
        memory = state.memory
        if proba[top] >= self.threshold and memory.get("top") == top:
            memory["run"] += 1
        else:
            memory["top"], memory["run"] = top, int(proba[top] >= self.threshold)
        if memory["run"] >= self.k and elapsed >= self.min_elapsed and self.belief.ready(state):
            return verdict_action(top)
        if self.decide_at_end and last:
            return verdict_action(top)
        return WAIT
