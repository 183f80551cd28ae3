"""Gymnasium environments: :class:`CollarScrewEnv` (``CollarScrew-v0``, one attempt) and
:class:`CollarScrewLineEnv` (``CollarScrewLine-v0``, one pin with retries)."""

from collar_gym.envs.collar_screw import ACTIONS, CollarScrewEnv
from collar_gym.envs.collar_screw_line import CollarScrewLineEnv, retry_plan

__all__ = ["ACTIONS", "CollarScrewEnv", "CollarScrewLineEnv", "retry_plan"]
