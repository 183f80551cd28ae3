"""Gymnasium environments: :class:`CollarScrewEnv`, registered as ``CollarScrew-v0``."""

from collar_gym.envs.collar_screw import ACTIONS, CollarScrewEnv

__all__ = ["ACTIONS", "CollarScrewEnv"]
