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


def native_and_sync(n: int, **kwargs) -> tuple[CollarScrewVectorEnv, SyncVectorEnv]:
    """The native vector env and Gymnasium's SyncVectorEnv of ``n`` copies, alike."""
    native = CollarScrewVectorEnv(n, **kwargs)
    sync = SyncVectorEnv(
        [lambda: gym.make("collar_gym:CollarScrew-v0", **kwargs) for _ in range(n)]
    )
    return native, sync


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
    native, sync = native_and_sync(4, **kwargs)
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


def _assert_same_obs(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_reset_mask_resets_only_the_selected_envs_as_sync_vector_env(dataset):
    kwargs = dict(dataset=dataset, split="all", window=8, stride=3)
    native, sync = native_and_sync(3, **kwargs)
    native.reset(seed=1)
    sync.reset(seed=1)
    rng = np.random.default_rng(4)
    masked = 0
    for k in range(200):
        if k % 7 == 3:
            mask = rng.random(3) < 0.5
            mask[rng.integers(3)] = True
            options = {"reset_mask": mask}
            seed = None if k % 2 else [10 * k + i for i in range(3)]
            obs_n, info_n = native.reset(seed=seed, options=options)
            obs_s, info_s = sync.reset(seed=seed, options={"reset_mask": mask.copy()})
            assert "reset_mask" in options  # the caller's dict is left as it is
            _assert_same_obs(obs_n, obs_s)
            assert_same_info(info_n, info_s)
            np.testing.assert_array_equal(info_n["_episode_id"], mask)
            masked += 1
        actions = np.where(rng.random(3) < 0.9, 0, rng.integers(1, 4, size=3))
        out_n, out_s = native.step(actions), sync.step(actions)
        _assert_same_obs(out_n[0], out_s[0])
        for a, b in zip(out_n[1:4], out_s[1:4], strict=True):
            np.testing.assert_array_equal(a, b)
        assert_same_info(out_n[4], out_s[4])
    assert masked > 20
    native.close()
    sync.close()


def test_a_masked_reset_keeps_the_others_and_clears_the_autoreset(dataset):
    envs = CollarScrewVectorEnv(3, dataset=dataset, split="all", window=8, stride=3)
    envs.reset(seed=0)
    for _ in range(3):
        envs.step(np.zeros(3, int))
    obs, _, terminated, _, _ = envs.step(np.array([1, 0, 0]))  # env 0 ends: autoreset next
    assert terminated.tolist() == [True, False, False]
    before = obs["elapsed"].ravel().copy()
    obs, info = envs.reset(options={"reset_mask": np.array([True, False, True])})
    assert obs["elapsed"].ravel().tolist() == [0.0, before[1], 0.0]
    assert info["_elapsed"].tolist() == [True, False, True]
    # env 0 was reset by the mask: its next step is a step (a wait's time cost), not a reset
    _, rewards, _, _, info = envs.step(np.zeros(3, int))
    assert rewards[0] < 0 and info["elapsed"][0] > 0


@pytest.mark.parametrize(
    ("mask", "error", "message"),
    [
        ([True, False], TypeError, r"options\['reset_mask'\]=\[True, False\]: expected a numpy"),
        (
            np.array([1, 0]),
            TypeError,
            r"of dtype int64: expected a numpy bool array of shape \(2,\)",
        ),
        (np.array([True, False, True]), ValueError, r"of shape \(3,\): expected .* shape \(2,\)"),
        (np.array([1, 0, 1]), ValueError, r"of shape \(3,\)"),
        (np.zeros(2, bool), ValueError, "selects nothing: .*with at least one True"),
    ],
)
def test_a_bad_reset_mask_is_refused_as_sync_vector_env_refuses_it(dataset, mask, error, message):
    kwargs = dict(dataset=dataset, split="all", window=8, stride=3)
    native, sync = native_and_sync(2, **kwargs)
    with pytest.raises(error, match=message):
        native.reset(options={"reset_mask": mask})
    with pytest.raises(error):  # the same kind of error
        sync.reset(options={"reset_mask": mask})


@pytest.mark.parametrize("actions", [[0, 0], [0, 0, 0, 0], [[0], [0], [0]], 0])
def test_step_refuses_another_number_of_actions(dataset, actions):
    envs = CollarScrewVectorEnv(3, dataset=dataset, split="all", window=8, stride=3)
    envs.reset(seed=0)
    with pytest.raises(ValueError, match=r"expected 3 actions, one per environment"):
        envs.step(np.array(actions))


def test_make_vec_refuses_wrappers_in_the_native_mode_only(dataset):
    """What the README and the docstring say: wrappers need ``vectorization_mode="sync"``."""
    wrappers = [gym.wrappers.FlattenObservation]
    with pytest.raises(gym.error.Error, match="wrappers"):
        gym.make_vec("collar_gym:CollarScrew-v0", 2, wrappers=wrappers, dataset=dataset)
    envs = gym.make_vec("collar_gym:CollarScrew-v0", 2, vectorization_mode="sync",
                        wrappers=wrappers, dataset=dataset, split="all", window=8)  # fmt: skip
    assert envs.reset(seed=0)[0].shape == (2, 8 * 6 + 1)
    envs.close()


def test_call_get_attr_and_set_attr_as_sync_vector_env(dataset):
    kwargs = dict(dataset=dataset, split="all", window=8, stride=3)
    native, sync = native_and_sync(3, **kwargs)
    native.reset(seed=2)
    sync.reset(seed=2)
    for _ in range(5):
        native.step(np.zeros(3, dtype=np.int64))
        sync.step(np.zeros(3, dtype=np.int64))
    assert native.get_attr("at_end") == sync.get_attr("at_end")
    assert native.call("episode_position", "v003") == sync.call("episode_position", "v003")
    assert [e.id for e in native.get_attr("episode")] == [e.id for e in sync.get_attr("episode")]
    native.set_attr("note", [1, 2, 3])
    native.set_attr("same", "x")
    assert native.get_attr("note") == (1, 2, 3) and native.get_attr("same") == ("x",) * 3
    with pytest.raises(ValueError, match="2 values for 3 environments"):
        native.set_attr("note", [1, 2])
    native.close()
    sync.close()


def test_metadata_and_spaces_are_sync_vector_env_s(dataset):
    """``render_fps`` follows the stride (a video of the copies plays at their pace)."""
    kwargs = dict(dataset=dataset, split="all", window=8, stride=50, render_mode="rgb_array")
    native, sync = native_and_sync(2, **kwargs)
    assert native.metadata == sync.metadata
    assert native.metadata["render_fps"] == 2  # one wait: 50 samples of 12 ms, 0.6 s
    assert native.single_observation_space == sync.single_observation_space
    assert native.observation_space == sync.observation_space
    assert native.action_space == sync.action_space
    native.close()
    sync.close()


@pytest.mark.parametrize("num_envs", [0, -1, 2.0, True])
def test_a_bad_number_of_environments_is_refused_by_name(dataset, num_envs):
    with pytest.raises(ValueError, match=f"num_envs must be a positive integer, got {num_envs}"):
        CollarScrewVectorEnv(num_envs, dataset=dataset, split="all", window=8)
