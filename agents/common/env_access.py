"""What a few policies read from the environment itself, not from the observation.

The observation carries no ground truth and no notice of the recording's end. Two
baselines need them: the oracle (the true outcome and jam onset: a lower bound on cost)
and the full-length classifier (the paper's setting, which sees the whole recording;
on the line, the robot knows when its screwing program has finished). They read
``env.unwrapped`` (the i-th sub-environment of a vectorised environment), the
environment's current episode and its position in it.
"""

from __future__ import annotations

from collar_gym.data import Episode


def base_env(env, index: int = 0):
    """The unwrapped ``CollarScrewEnv`` behind ``env`` (or behind a VecEnv's ``index``-th)."""
    if hasattr(env, "envs"):
        env = env.envs[index]
    return env.unwrapped


def current_episode(env, index: int = 0) -> Episode:
    """The episode the environment replays now (replay source)."""
    return base_env(env, index).episode


def is_last_step(env, index: int = 0) -> bool:
    """Whether the current observation shows the recording's last sample."""
    return base_env(env, index).at_end


def episode_ids(env, index: int = 0) -> list[str]:
    """Ids of the episodes the environment replays (its split), in dataset order."""
    return list(base_env(env, index).dataset.ids)


def sample_period(env, index: int = 0) -> float:
    """Seconds between two samples of the environment's episodes."""
    return base_env(env, index).period
