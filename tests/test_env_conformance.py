"""CollarScrew-v0 against Gymnasium's and Stable-Baselines3's checkers, wrappers and vector envs."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.wrappers import (
    FlattenObservation,
    NormalizeObservation,
    RecordEpisodeStatistics,
    TimeLimit,
)
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import collar_gym  # noqa: F401  (registers CollarScrew-v0)
from tests.support.learnable import learnable_dataset

ENV_ID = "collar_gym:CollarScrew-v0"
#: SB3's advice for any observation that is not a vector or an image; the (window, C)
#: signals are neither by design, and SB3's MultiInputPolicy flattens them as they are.
SB3_SHAPE_ADVICE = "Your observation signals has an unconventional shape"


@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_gymnasium_checker_passes_without_warnings(small_dataset, render_mode):
    env = gym.make(ENV_ID, dataset=small_dataset, window=16, render_mode=render_mode)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


def test_sb3_checker_passes(small_dataset):
    env = gym.make(ENV_ID, dataset=small_dataset, window=16)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=SB3_SHAPE_ADVICE)
        sb3_check_env(env.unwrapped)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(FlattenObservation(env.unwrapped))


def test_standard_wrappers(small_dataset):
    env = gym.make(ENV_ID, dataset=small_dataset, window=8, stride=5)
    env = NormalizeObservation(FlattenObservation(RecordEpisodeStatistics(env)))
    assert env.observation_space.shape == (8 * 6 + 1,)
    obs, _ = env.reset(seed=0)
    total, terminated = 0.0, False
    while not terminated:
        obs, reward, terminated, truncated, info = env.step(0)
        total += reward
        assert obs.shape == (49,) and np.isfinite(obs).all() and not truncated
    assert info["episode"]["r"] == pytest.approx(total)
    assert (
        info["episode"]["l"] == len(small_dataset.split("train").by_id(info["episode_id"])) // 5 + 1
    )

    limited = TimeLimit(gym.make(ENV_ID, dataset=small_dataset), max_episode_steps=3)
    limited.reset(seed=0)
    results = [limited.step(0) for _ in range(3)]
    assert [r[3] for r in results] == [False, False, True]
    assert not any(r[2] for r in results)


def test_normalisation_is_reachable_through_wrappers(small_dataset):
    env = FlattenObservation(gym.make(ENV_ID, dataset=small_dataset))
    assert env.get_wrapper_attr("channels") == collar_gym.data.FT_CHANNELS
    assert env.get_wrapper_attr("mean").shape == env.get_wrapper_attr("std").shape == (6,)


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_vector_envs(small_dataset, mode):
    envs = gym.make_vec(
        ENV_ID, num_envs=2, vectorization_mode=mode, dataset=small_dataset, window=8, stride=50
    )
    try:
        obs, infos = envs.reset(seed=3)
        assert obs["signals"].shape == (2, 8, 6) and obs["elapsed"].shape == (2, 1)
        assert infos["episode_id"][0] != infos["episode_id"][1]  # seeds 3 and 4 differ
        ended = 0
        for _ in range(20):
            obs, rewards, terminated, truncated, infos = envs.step(np.array([0, 2]))
            assert np.isfinite(obs["signals"]).all() and rewards.shape == (2,)
            ended += int(terminated[1])
        assert ended >= 9  # env 1 commits every other step (next-step autoreset)
    finally:
        envs.close()


def test_make_without_prior_import(tmp_path):
    from collar_gym.data import write_dataset
    from tests.conftest import make_episode

    outcomes = ["mounted"] * 6 + ["not_mounted"] * 5 + ["jammed"] * 5
    episodes = [make_episode(f"x{i:03d}", o, length=60, seed=i) for i, o in enumerate(outcomes)]
    write_dataset(episodes, tmp_path / "data")
    code = (
        "import sys, gymnasium as gym\n"
        "assert 'collar_gym' not in sys.modules\n"
        "env = gym.make('collar_gym:CollarScrew-v0', window=4)\n"
        "obs, info = env.reset(seed=0)\n"
        "print(obs['signals'].shape, info['episode_id'])\n"
    )
    env = {
        **os.environ,
        "COLLAR_GYM_DATA": str(tmp_path / "data"),
        "COLLAR_GYM_CACHE": str(tmp_path / "cache"),
    }
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("(4, 6) x0")


def test_random_steps_stay_finite(small_dataset):
    """100,000 steps of a policy that mostly waits, so both episode ends occur."""
    env = gym.make(ENV_ID, dataset=small_dataset, split="all", window=32, stride=4)
    rng = np.random.default_rng(0)
    actions = np.where(rng.random(100_000) < 0.97, 0, rng.integers(1, 4, 100_000))
    obs, _ = env.reset(seed=0)
    committed = accepted = 0
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(int(action))
        if not (np.isfinite(obs["signals"]).all() and np.isfinite(reward)):
            raise AssertionError(f"non-finite output in episode {info['episode_id']}")
        if terminated:
            committed += info["committed"]
            accepted += not info["committed"]
            obs, _ = env.reset()
    assert committed > 100 and accepted > 100


def _mean_return(env, act) -> float:
    """The mean return of ``act(obs) -> action`` over every episode of the env's split, once each."""
    returns = []
    for i in range(len(env.unwrapped.dataset)):
        obs, _ = env.reset(seed=0, options={"episode": i})
        total, terminated = 0.0, False
        while not terminated:
            obs, reward, terminated, _, _ = env.step(act(obs))
            total += reward
        returns.append(total)
    return float(np.mean(returns))


def test_sb3_ppo_learns_on_it():
    """PPO's return rises from its untrained policy's to beyond any constant action's.

    The learnable episodes differ by class only in their torque and rotation after
    contact: an agent that beats every constant action (at best about -1.3 here) reads
    the signals; one that learns nothing stays at or below it.
    """
    pytest.importorskip("torch")
    from stable_baselines3 import PPO

    from classifiers.placement import torch_threads

    env = gym.make(ENV_ID, dataset=learnable_dataset(), split="all", window=16, stride=40)
    model = PPO("MultiInputPolicy", env, n_steps=256, batch_size=64, n_epochs=4,
                learning_rate=3e-3, seed=0, device="cpu")  # fmt: skip

    def greedy(obs):
        return int(model.predict(obs, deterministic=True)[0])

    constant = max(_mean_return(env, lambda obs, a=a: a) for a in range(env.action_space.n))
    with torch_threads(1):
        before = _mean_return(env, greedy)
        model.learn(total_timesteps=2048)
        after = _mean_return(env, greedy)
    assert after > before + 0.5, (before, after)
    assert after > constant + 0.3, (constant, after)
