"""Gymnasium environments: :class:`CollarScrewEnv` (``CollarScrew-v0``, one attempt) and
:class:`CollarScrewLineEnv` (``CollarScrewLine-v0``, one pin with retries), their actions
(:mod:`collar_gym.envs.actions`) and sources of attempts (:mod:`collar_gym.envs.sources`)."""

from collar_gym.envs.actions import ACTIONS, WAIT, action_verdict, verdict_action
from collar_gym.envs.collar_screw import CollarScrewEnv
from collar_gym.envs.collar_screw_line import CollarScrewLineEnv, retry_plan

__all__ = [
    "ACTIONS", "WAIT", "CollarScrewEnv", "CollarScrewLineEnv", "action_verdict", "retry_plan",
    "verdict_action",
]  # fmt: skip
