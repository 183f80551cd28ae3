"""Baselines: the paper's full-length classifier and the line without any check.

``full_length`` is the paper's setting: the classifier sees the whole recording and
gives its verdict at the end. ``always_mounted`` never aborts: every attempt runs to the
end and is accepted, which is what the line does without a failure predictor.
"""

from __future__ import annotations

import numpy as np

from agents.common.belief import Belief, bayes_verdict
from agents.common.env_access import is_last_step
from agents.common.policies import WAIT, VerdictPolicy, verdict_action
from agents.common.stream import StreamState
from collar_gym.costs import TaskCosts


class FullLengthPolicy(VerdictPolicy):
    """Wait to the recording's last step, then commit the classifier's verdict.

    It reads the end of the recording from the environment it is bound to
    (:mod:`agents.common.env_access`), and scores the stream only there.

    :param belief: the classifier's belief.
    :param costs: None: the top class (the paper's verdict, policy ``full_length``); a
        :class:`~collar_gym.costs.TaskCosts`: the verdict of least expected cost under the
        calibrated belief (``full_length_bayes``), which separates the gain of deciding
        early from the gain of weighing the cost matrix.
    :param env: the environment it acts on; required before the first step.
    """

    name = "full_length"

    def __init__(self, belief: Belief, costs: TaskCosts | None = None, env=None) -> None:
        self.belief = belief
        self.costs = costs
        if costs is not None:
            self.name = "full_length_bayes"
        super().__init__(env)

    def act(self, state: StreamState, new_rows: np.ndarray, elapsed: float, index: int) -> int:
        if self.env is None:
            raise ValueError(
                "full_length needs the environment to see the recording's end: bind(env)"
            )
        if not is_last_step(self.env, index):
            return WAIT
        if self.costs is None:
            return verdict_action(int(np.argmax(self.belief.final(state, raw=True))))
        return verdict_action(int(bayes_verdict(self.belief.final(state), self.costs)[0]))


class AlwaysMountedPolicy(VerdictPolicy):
    """Never abort: wait to the end, where the attempt counts as an accepted "mounted"."""

    name = "always_mounted"
    needs_stream = False

    def __init__(self, env=None) -> None:
        super().__init__(env)

    def act(self, state: StreamState, new_rows: np.ndarray, elapsed: float, index: int) -> int:
        return WAIT
