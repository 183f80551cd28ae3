"""What a few policies read from the environment itself, not from the observation.

The observation carries no ground truth and no notice of the recording's end. Two
baselines need them: the oracle (the true outcome and jam onset: a lower bound on cost)
and the full-length classifier (the paper's setting, which sees the whole recording;
on the line, the robot knows when its screwing program has finished). They read
``env.unwrapped`` (the i-th sub-environment of a vectorised environment), the
environment's current episode and its position in it. The sub-environments of a VecEnv
in other processes (SB3's ``SubprocVecEnv``) are read through its ``get_attr``.
"""

from __future__ import annotations

from typing import Any

from stable_baselines3.common.vec_env import VecEnv

from collar_gym.data import Episode


def base_env(env, index: int = 0):
    """The unwrapped ``CollarScrewEnv`` behind ``env`` (or behind a VecEnv's ``index``-th).

    :raises TypeError: for a VecEnv whose environments live in other processes
        (read them with :func:`env_attribute`).
    :raises ValueError: for an ``index`` past 0 of a single environment (a policy bound to
        one environment and given a batch would read every episode from it).
    """
    if hasattr(env, "envs"):
        env = env.envs[index]
    elif isinstance(env, VecEnv):
        raise TypeError(
            f"{type(env).__name__} keeps its environments in other processes; "
            "read their attributes with env_attribute"
        )
    elif index != 0:
        raise ValueError(
            f"environment {index} of a batch, but {env} is one environment: bind the policy "
            "(policy.bind(env)) to the vector env the observations come from"
        )
    return env.unwrapped


def env_attribute(env, name: str, index: int = 0) -> Any:
    """Attribute ``name`` of the ``CollarScrewEnv`` behind ``env`` (or a VecEnv's ``index``-th)."""
    if isinstance(env, VecEnv) and not hasattr(env, "envs"):
        return env.get_attr(name, indices=[index])[0]
    return getattr(base_env(env, index), name)


def current_episode(env, index: int = 0) -> Episode:
    """The episode the environment replays now (replay source)."""
    return env_attribute(env, "episode", index)


def is_last_step(env, index: int = 0) -> bool:
    """Whether the current observation shows the recording's last sample."""
    return env_attribute(env, "at_end", index)


def episode_ids(env, index: int = 0) -> list[str]:
    """Ids of the episodes the environment replays (its split), in dataset order."""
    return list(base_env(env, index).dataset.ids)


def sample_period(env, index: int = 0) -> float:
    """Seconds between two samples of the environment's episodes."""
    return env_attribute(env, "period", index)
