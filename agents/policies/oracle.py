"""The oracle: commits the true outcome at the first step, a lower bound on the cost.

It reads the truth from the environment (:func:`agents.common.env_access.current_episode`:
``env.unwrapped.episode``, the i-th sub-environment's for a VecEnv). Committing the right
verdict at once costs no verdict cost, no damage (nothing has been screwed after a jam's
onset yet) and no time (it commits on the first observation): no policy can pay less.
With ``at_onset=True`` it instead waits until a jam's onset and aborts there, and lets the
other outcomes run to the end: a perfect detector that needs the failure to have happened.
"""

from __future__ import annotations

import numpy as np

from agents.common.env_access import current_episode, is_last_step
from agents.common.policies import WAIT, VerdictPolicy, verdict_action
from agents.common.stream import StreamState
from collar_gym.data import Outcome


class OraclePolicy(VerdictPolicy):
    """Commit the true outcome: at the first step, or (``at_onset``) when it has happened.

    :param at_onset: wait for a jam's onset (or the recording's end for other outcomes).
    :param env: the environment it acts on; required before the first step.
    """

    name = "oracle"
    needs_stream = False

    def __init__(self, at_onset: bool = False, env=None) -> None:
        self.at_onset = at_onset
        super().__init__(env)

    def act(self, state: StreamState, new_rows: np.ndarray, elapsed: float, index: int) -> int:
        if self.env is None:
            raise ValueError("the oracle reads the true outcome from its environment: bind(env)")
        episode = current_episode(self.env, index)
        commit = verdict_action(episode.label)
        if not self.at_onset:
            return commit
        onset = episode.since_start("jam_onset")
        if episode.outcome is Outcome.JAMMED and onset is not None and elapsed >= onset:
            return commit
        return commit if is_last_step(self.env, index) else WAIT
