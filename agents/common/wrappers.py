"""Gymnasium wrappers the agents train and evaluate with."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np


class ReplaySubset(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Replay only some episodes of the environment's split, in a seeded random order.

    The environment keeps the normalisation of its whole dataset's training split, so an
    agent trained on validation episodes sees the same observations it will be tested on.
    ``reset(options={"episode": ...})`` still picks any episode explicitly.

    :param env: a ``CollarScrew-v0`` environment on the replay source.
    :param episode_ids: the ids to draw from (all in the environment's split).
    """

    def __init__(self, env: gym.Env, episode_ids: Sequence[str]) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, episode_ids=episode_ids)  # env.spec
        gym.Wrapper.__init__(self, env)
        known = set(env.unwrapped.dataset.ids)
        unknown = [i for i in episode_ids if i not in known]
        if not episode_ids or unknown:
            raise ValueError(
                f"episode ids not in the environment's split: {unknown[:5] or 'none given'}"
            )
        self.episode_ids = list(episode_ids)
        self._rng = np.random.default_rng()
        self._order: list[str] = []

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
            self._order = []
        if not (options and "episode" in options):
            if not self._order:  # a new permutation each pass, as the environment does
                self._order = [
                    self.episode_ids[i] for i in self._rng.permutation(len(self.episode_ids))
                ]
            options = {**(options or {}), "episode": self._order.pop()}
        return self.env.reset(seed=seed, options=options)
