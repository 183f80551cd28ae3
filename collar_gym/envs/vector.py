"""A native vector of ``CollarScrew-v0`` environments, what ``gym.make_vec`` builds by default.

Each sub-environment is a :class:`~collar_gym.envs.collar_screw.CollarScrewEnv` stepping as
on its own (one implementation of the task); this class only batches. Gymnasium's
``SyncVectorEnv`` batches a Dict observation and every info key of every sub-environment
through generic, type-dispatched helpers on each step, which costs more than a replay step
itself; here the observation is written into preallocated arrays and the info keys every
step carries are gathered one key at a time. The results match ``SyncVectorEnv``'s
(``NEXT_STEP`` autoreset, the same info layout with ``_key`` masks, partial resets with
``options["reset_mask"]``, ``call``, ``get_attr`` and ``set_attr``), which tests check. ``gym.make_vec`` refuses ``wrappers=`` with
this native entry point; ``vectorization_mode="sync"`` wraps each copy instead.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from gymnasium.wrappers import TimeLimit

from collar_gym.envs.collar_screw import CollarScrewEnv

#: The info keys of every step, gathered column-wise; others (the end's) key by key.
STEP_KEYS: tuple[str, ...] = (
    "cost_verdict",
    "cost_time",
    "cost_damage",
    "phase",
    "episode_id",
    "elapsed",
)


class CollarScrewVectorEnv(VectorEnv):
    """``num_envs`` copies of ``CollarScrew-v0`` stepped in this process.

    :param num_envs: how many environments (a positive integer).
    :param copy: return a copy of the batched observation (as ``SyncVectorEnv`` does).
    :param max_episode_steps: truncate each copy's episodes after that many steps (Gymnasium's
        ``TimeLimit`` around it, as ``gym.make`` would add); None: never (the env itself never
        truncates).
    :param kwargs: the :class:`CollarScrewEnv` arguments, the same for every copy. A
        ``Dataset`` object is shared; a folder's table is memory-mapped once.
    """

    metadata = {**CollarScrewEnv.metadata, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        copy: bool = True,
        max_episode_steps: int | None = None,
        **kwargs: Any,
    ) -> None:
        if (
            isinstance(num_envs, bool)
            or not isinstance(num_envs, (int, np.integer))
            or num_envs < 1
        ):
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        self.envs: list[gym.Env] = [CollarScrewEnv(**kwargs) for _ in range(num_envs)]
        if max_episode_steps is not None:
            self.envs = [TimeLimit(env, max_episode_steps) for env in self.envs]
        self.num_envs = int(num_envs)
        self.copy = copy
        first = self.envs[0]
        # the copies' metadata, whose render_fps follows the stride (as SyncVectorEnv's)
        self.metadata = {**first.metadata, "autoreset_mode": AutoresetMode.NEXT_STEP}
        self.render_mode = first.render_mode
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._signals = np.zeros((num_envs, *first.observation_space["signals"].shape), np.float32)
        self._elapsed = np.zeros((num_envs, 1), np.float32)
        self._rewards = np.zeros(num_envs, np.float64)
        self._terminations = np.zeros(num_envs, np.bool_)
        self._truncations = np.zeros(num_envs, np.bool_)
        self._autoreset = np.zeros(num_envs, np.bool_)
        self._all = np.ones(num_envs, np.bool_)

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Reset every environment, or those ``options["reset_mask"]`` selects.

        :param seed: None, an int (environment ``i`` is seeded with ``seed + i``) or one seed
            per environment (only the selected ones are used).
        :param options: passed to each environment reset, but for ``reset_mask``: a (num_envs,)
            bool array selecting the environments to reset, as in ``SyncVectorEnv``; the others
            keep their episode and observation, and the infos hold the reset ones' only (their
            ``_key`` masks say which). The caller's dict is left as it is.
        :raises TypeError: for a ``reset_mask`` that is not a bool numpy array (as
            ``SyncVectorEnv``).
        :raises ValueError: for a ``reset_mask`` of another shape or selecting nothing, or a
            seed list of another length.
        """
        if seed is None or isinstance(seed, int):
            seeds = [None if seed is None else seed + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"{len(seeds)} seeds for {self.num_envs} environments")
        mask = self._all
        if options is not None and "reset_mask" in options:
            options = dict(options)  # not the caller's: it keeps its mask
            mask = self._reset_mask(options.pop("reset_mask"))
        infos: list[dict[str, Any] | None] = [None] * self.num_envs
        for i, (env, s) in enumerate(zip(self.envs, seeds, strict=True)):
            if mask[i]:
                obs, infos[i] = env.reset(seed=s, options=options)
                self._put(i, obs)
        self._autoreset[mask] = False
        return self._observation(), self._batch(infos)

    def step(
        self, actions: np.ndarray
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every environment; one that ended on the last call is reset instead.

        :param actions: one action per environment, shape ``(num_envs,)``.
        :raises ValueError: for another number of actions.
        """
        infos = []
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs,):
            raise ValueError(
                f"actions of shape {actions.shape}: expected {self.num_envs} actions, one per "
                f"environment (shape ({self.num_envs},))"
            )
        actions = actions.tolist()  # plain ints: the env's fast path
        autoreset = self._autoreset.tolist()
        for i, env in enumerate(self.envs):
            if autoreset[i]:
                obs, info = env.reset()
                reward, terminated, truncated = 0.0, False, False
            else:
                obs, reward, terminated, truncated, info = env.step(actions[i])
            self._put(i, obs)
            self._rewards[i] = reward
            self._terminations[i] = terminated
            self._truncations[i] = truncated
            infos.append(info)
        np.logical_or(self._terminations, self._truncations, out=self._autoreset)
        return (
            self._observation(),
            self._rewards.copy(),
            self._terminations.copy(),
            self._truncations.copy(),
            self._batch(infos),
        )

    def render(self) -> tuple[np.ndarray | None, ...]:
        return tuple(env.render() for env in self.envs)

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """Each sub-environment's ``name``: called with the arguments when it is a method,
        else its value (as ``SyncVectorEnv.call``)."""
        found = [env.get_wrapper_attr(name) for env in self.envs]
        return tuple(f(*args, **kwargs) if callable(f) else f for f in found)

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """Each sub-environment's attribute ``name`` (as ``SyncVectorEnv.get_attr``)."""
        return self.call(name)

    def set_attr(self, name: str, values: Any) -> None:
        """Set ``name`` on every sub-environment: one value each from a list or tuple of
        ``num_envs``, else the same value for all (as ``SyncVectorEnv.set_attr``).

        :raises ValueError: for a list or tuple of another length.
        """
        if not isinstance(values, list | tuple):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(
                f"set_attr({name!r}): {len(values)} values for {self.num_envs} environments"
            )
        for env, value in zip(self.envs, values, strict=True):
            env.set_wrapper_attr(name, value)

    def close_extras(self, **kwargs: Any) -> None:
        for env in self.envs:
            env.close()

    def _reset_mask(self, mask: Any) -> np.ndarray:
        """``options["reset_mask"]`` once checked as ``SyncVectorEnv`` checks it."""
        n = self.num_envs
        expected = f"expected a numpy bool array of shape ({n},) with at least one True"
        # SyncVectorEnv's checks, in its order and with its kinds of error
        if not isinstance(mask, np.ndarray):
            raise TypeError(f"options['reset_mask']={mask!r}: {expected}")
        if mask.shape != (n,):
            raise ValueError(f"options['reset_mask'] of shape {mask.shape}: {expected}")
        if mask.dtype != np.bool_:
            raise TypeError(f"options['reset_mask'] of dtype {mask.dtype}: {expected}")
        if not mask.any():
            raise ValueError(f"options['reset_mask']={mask!r} selects nothing: {expected}")
        return mask

    def _put(self, i: int, obs: dict[str, np.ndarray]) -> None:
        self._signals[i] = obs["signals"]
        self._elapsed[i] = obs["elapsed"]

    def _observation(self) -> dict[str, np.ndarray]:
        if self.copy:
            return {"signals": self._signals.copy(), "elapsed": self._elapsed.copy()}
        return {"signals": self._signals, "elapsed": self._elapsed}

    def _batch(self, infos: list[dict[str, Any] | None]) -> dict[str, Any]:
        """Sub-environment infos in ``SyncVectorEnv``'s layout: arrays and ``_key`` masks.

        :param infos: each environment's info, None for one not reset (a masked reset).
        """
        batched: dict[str, Any] = {}
        first = infos[0]
        every = all(info is not None for info in infos)
        for key in STEP_KEYS if every else ():
            if key in first and all(key in info for info in infos):
                value = first[key]
                dtype = type(value) if type(value) in (int, float, bool) else object
                batched[key] = np.array([info[key] for info in infos], dtype=dtype)
                batched[f"_{key}"] = self._all.copy()
        done = batched.keys() & set(STEP_KEYS)
        for i, info in enumerate(infos):
            if info is None or len(info) == len(done):  # not reset, or only the keys above
                continue
            for key in info.keys() - done:
                value = info[key]
                if key not in batched:
                    kind = type(value)
                    batched[key] = (
                        np.zeros(self.num_envs, kind)
                        if kind in (int, float, bool) or issubclass(kind, np.number)
                        else np.full(self.num_envs, None, object)
                    )
                    batched[f"_{key}"] = np.zeros(self.num_envs, np.bool_)
                batched[key][i] = value
                batched[f"_{key}"][i] = True
        return batched
