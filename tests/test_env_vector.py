"""The native vector env gives what Gymnasium's SyncVectorEnv gives, step for step."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import SyncVectorEnv

from collar_gym.data import Dataset
from collar_gym.envs.vector import CollarScrewVectorEnv
from tests.conftest import make_episode


@pytest.fixture(scope="module")
def dataset() -> Dataset:
    outcomes = ["mounted"] * 12 + ["not_mounted"] * 5 + ["jammed"] * 3
    return Dataset(
        [make_episode(f"v{i:03d}", o, length=40 + 7 * i, seed=i) for i, o in enumerate(outcomes)]
    )


def assert_same_info(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
        assert a[key].dtype == b[key].dtype, key


def test_make_vec_uses_the_native_vector_env(dataset):
    envs = gym.make_vec("collar_gym:CollarScrew-v0", 3, dataset=dataset, split="all")
    assert isinstance(envs, CollarScrewVectorEnv) and envs.num_envs == 3
    assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP


def test_native_matches_sync_vector_env_with_autoreset(dataset):
    kwargs = dict(dataset=dataset, split="all", window=8, stride=3)
    native = CollarScrewVectorEnv(4, **kwargs)
    sync = SyncVectorEnv(
        [lambda: gym.make("collar_gym:CollarScrew-v0", **kwargs) for _ in range(4)]
    )
    obs_n, info_n = native.reset(seed=7)
    obs_s, info_s = sync.reset(seed=7)
    for key in obs_n:
        np.testing.assert_array_equal(obs_n[key], obs_s[key])
    assert_same_info(info_n, info_s)
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(300):
        actions = np.where(rng.random(4) < 0.97, 0, rng.integers(1, 4, size=4))
        out_n, out_s = native.step(actions), sync.step(actions)
        for key in out_n[0]:
            np.testing.assert_array_equal(out_n[0][key], out_s[0][key])
        for a, b in zip(out_n[1:4], out_s[1:4], strict=True):
            np.testing.assert_array_equal(a, b)
        assert_same_info(out_n[4], out_s[4])
        ended += int(out_n[2].sum())
    assert ended > 10  # verdicts and recordings' ends, each followed by an autoreset
    native.close()
    sync.close()


def test_a_time_limit_truncates_as_in_sync_vector_env(dataset):
    kwargs = dict(dataset=dataset, split="all", window=8, stride=3, max_episode_steps=4)
    native = gym.make_vec("collar_gym:CollarScrew-v0", 2, **kwargs)
    sync = gym.make_vec("collar_gym:CollarScrew-v0", 2, vectorization_mode="sync", **kwargs)
    assert isinstance(native, CollarScrewVectorEnv)
    native.reset(seed=3)
    sync.reset(seed=3)
    truncated = 0
    for _ in range(20):
        out_n, out_s = native.step(np.zeros(2, int)), sync.step(np.zeros(2, int))
        for a, b in zip(out_n[1:4], out_s[1:4], strict=True):
            np.testing.assert_array_equal(a, b)
        truncated += int(out_n[3].sum())
    assert truncated >= 6  # every fifth step of each copy: four waits, then the reset
