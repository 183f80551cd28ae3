"""CollarScrew-v0 on hand-made episodes: observations, actions, rewards, episode end, seeding."""

from __future__ import annotations

import numpy as np
import pytest

from collar_gym.costs import TaskCosts
from collar_gym.data import CHANNELS, CLASSES, FT_CHANNELS, SAMPLE_PERIOD, Dataset, Episode
from collar_gym.envs.collar_screw import CollarScrewEnv

FT = [CHANNELS.index(c) for c in FT_CHANNELS]


def hand_episode(
    episode_id: str, outcome: str, length: int, level: float = 0.0, jam_onset: float | None = None
) -> Episode:
    """An episode whose sample k has value ``level + k`` in channel ``fx`` and ``level`` elsewhere."""
    signals = np.full((length, len(CHANNELS)), level, dtype=np.float32)
    signals[:, CHANNELS.index("fx")] += np.arange(length)
    time = np.arange(length) * SAMPLE_PERIOD
    phases = (np.arange(length) * 3 // length).astype(np.int8)
    events = {} if jam_onset is None else {"jam_onset": jam_onset}
    return Episode(episode_id, outcome, signals, time, phases=phases, events=events)


@pytest.fixture
def hand_dataset() -> Dataset:
    """15 episodes, 5 per class, of 20 to 34 samples; jams start at their 10th sample."""
    episodes = []
    for i in range(15):
        outcome = CLASSES[i % 3]
        onset = 10 * SAMPLE_PERIOD if outcome == "jammed" else None
        episodes.append(hand_episode(f"h{i:02d}", outcome, 20 + i, level=float(i), jam_onset=onset))
    return Dataset(episodes)


def make_env(dataset: Dataset, **kwargs) -> CollarScrewEnv:
    # a window within the hand-written episodes' 34 samples, unless a test sets its own
    return CollarScrewEnv(dataset=dataset, **{"split": "all", "window": 16, **kwargs})


def start(env: CollarScrewEnv, episode_id: str):
    return env.reset(seed=0, options={"episode": episode_id})


def test_spaces_follow_the_configuration(hand_dataset):
    env = make_env(hand_dataset, window=8, channels="ft+rot")
    assert env.action_space.n == 4
    assert env.observation_space["signals"].shape == (8, 7)
    assert env.observation_space["signals"].dtype == np.float32
    assert env.observation_space["elapsed"].shape == (1,)
    assert env.channels == FT_CHANNELS + ("rotz",)
    obs, info = env.reset(seed=1)
    assert obs in env.observation_space
    assert set(info) == {"phase", "episode_id", "elapsed"}


def test_normalisation_uses_training_split_statistics(hand_dataset):
    env = make_env(hand_dataset, split="test")
    train = hand_dataset.split("train")
    raw = np.concatenate([e.signals[:, FT] for e in train]).astype(np.float64)
    std = raw.std(axis=0)
    std[std < 1e-8] = 1.0
    np.testing.assert_allclose(env.mean, raw.mean(axis=0), rtol=1e-6)
    np.testing.assert_allclose(env.std, std, rtol=1e-6)
    assert set(env.dataset.ids) == set(hand_dataset.split("test").ids)


def test_window_is_zero_padded_with_newest_sample_last(hand_dataset):
    env = make_env(hand_dataset, window=4)
    episode = hand_dataset.by_id("h04")
    z = (episode.signals[:, FT] - env.mean) / env.std
    obs, info = start(env, "h04")
    np.testing.assert_array_equal(obs["signals"][:3], 0.0)
    np.testing.assert_allclose(obs["signals"][3], z[0], rtol=1e-5, atol=1e-6)
    assert obs["elapsed"][0] == 0.0 and info["episode_id"] == "h04"
    for _ in range(2):
        obs, *_ = env.step(0)
    np.testing.assert_array_equal(obs["signals"][0], 0.0)
    np.testing.assert_allclose(obs["signals"][1:], z[:3], rtol=1e-5, atol=1e-6)
    for _ in range(5):
        obs, *_ = env.step(0)
    np.testing.assert_allclose(obs["signals"], z[4:8], rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(obs["elapsed"], [7 * SAMPLE_PERIOD], rtol=1e-6)
    # inverting the exposed normalisation gives the recorded forces back
    np.testing.assert_allclose(
        obs["signals"] * env.std + env.mean, episode.signals[4:8, FT], atol=1e-4
    )


def test_wait_costs_time_and_reports_terms(hand_dataset):
    env = make_env(hand_dataset, stride=3, time_cost=2.0)
    start(env, "h00")
    obs, reward, terminated, truncated, info = env.step(0)
    assert not terminated and not truncated
    assert info["elapsed"] == pytest.approx(3 * SAMPLE_PERIOD)
    assert info["cost_time"] == pytest.approx(2.0 * 3 * SAMPLE_PERIOD)
    assert info["cost_verdict"] == 0.0 and info["cost_damage"] == 0.0
    assert reward == pytest.approx(-info["cost_time"])
    assert info["phase"] == "alignment" and info["episode_id"] == "h00"
    assert "outcome" not in info


@pytest.mark.parametrize("action", [1, 2, 3])
def test_each_verdict_ends_the_episode_at_its_matrix_cost(hand_dataset, action):
    costs = TaskCosts()
    env = make_env(hand_dataset, costs=costs)
    for episode_id, true in (("h00", 0), ("h01", 1), ("h02", 2)):
        start(env, episode_id)
        for _ in range(5):
            env.step(0)
        obs, reward, terminated, truncated, info = env.step(action)
        assert terminated and not truncated
        assert info["verdict"] == CLASSES[action - 1] and info["outcome"] == CLASSES[true]
        assert info["committed"] is True
        assert info["cost_verdict"] == costs.matrix[true, action - 1]
        assert info["decision_time"] == pytest.approx(5 * SAMPLE_PERIOD)
        assert obs in env.observation_space


def test_jam_return_by_hand(hand_dataset):
    """h02 is a jam of 22 samples with onset at 0.12 s (its 10th sample)."""
    env = make_env(hand_dataset, time_cost=1.0, damage_cost=10.0)
    start(env, "h02")
    rewards, infos = [], []
    for _ in range(15):  # newest sample: index 15, t = 0.18 s
        _, reward, _, _, info = env.step(0)
        rewards.append(reward)
        infos.append(info)
        assert info["cost_damage"] == 0.0  # damage is charged on the deciding step only
    _, reward, terminated, _, info = env.step(2)  # "not mounted" on a jam: the wrong recovery
    rewards.append(reward)
    infos.append(info)
    assert terminated
    # by hand: time 1.0 * 0.18 s; damage 10 * (0.18 - 0.12) s; verdict matrix[jammed, not_mounted] = 3
    assert sum(i["cost_time"] for i in infos) == pytest.approx(0.18)
    assert info["cost_damage"] == pytest.approx(0.6)
    assert info["cost_verdict"] == 3.0
    assert sum(rewards) == pytest.approx(-(0.18 + 0.6 + 3.0))
    for r, i in zip(rewards, infos, strict=True):
        assert r == pytest.approx(-(i["cost_verdict"] + i["cost_time"] + i["cost_damage"]))


def test_deciding_before_the_jam_costs_no_damage(hand_dataset):
    env = make_env(hand_dataset)
    start(env, "h02")
    env.step(0)
    *_, info = env.step(3)
    assert info["cost_damage"] == 0.0 and info["cost_verdict"] == 0.0


def test_end_of_recording_is_an_accepted_mounted(hand_dataset):
    """h01 is a failed mount of 21 samples: waiting through it passes it as mounted."""
    env = make_env(hand_dataset, stride=8, time_cost=1.0)
    start(env, "h01")
    elapsed, charged = [], []
    for _ in range(3):  # samples seen: 9, 17, 21 (the stride stops at the last sample)
        _, reward, terminated, _, info = env.step(0)
        assert not terminated and reward == -info["cost_time"]
        elapsed.append(info["elapsed"])
        charged.append(info["cost_time"])
    np.testing.assert_allclose(elapsed, np.array([8, 16, 20]) * SAMPLE_PERIOD)
    # time_cost 1 per second: the last wait watched 4 samples and charges those alone
    np.testing.assert_allclose(charged, np.array([8, 8, 4]) * SAMPLE_PERIOD)
    obs, reward, terminated, truncated, info = env.step(0)  # waiting past the end
    assert terminated and not truncated
    assert info["verdict"] == "mounted" and info["committed"] is False
    assert info["outcome"] == "not_mounted" and info["cost_verdict"] == 5.0
    assert info["cost_time"] == 0.0 and reward == -5.0
    assert info["decision_time"] == pytest.approx(20 * SAMPLE_PERIOD)


def test_end_of_recording_on_a_jam_charges_damage_to_the_end(hand_dataset):
    env = make_env(hand_dataset, stride=100, damage_cost=1.0)
    start(env, "h05")  # a jam of 25 samples, onset 0.12 s, last sample at 0.288 s
    env.step(0)
    _, reward, terminated, _, info = env.step(0)
    assert terminated and info["cost_verdict"] == 10.0
    assert info["cost_damage"] == pytest.approx(24 * SAMPLE_PERIOD - 0.12)


def test_phase_follows_the_newest_sample(hand_dataset):
    env = make_env(hand_dataset)
    _, info = start(env, "h00")  # 20 samples: phases change at samples 7 and 14
    phases = [info["phase"]]
    for _ in range(19):
        phases.append(env.step(0)[-1]["phase"])
    assert phases == ["alignment"] * 7 + ["backspin"] * 7 + ["screwing"] * 6


def test_episode_order_is_a_seeded_permutation_per_pass(hand_dataset):
    env = make_env(hand_dataset, split="all")

    def ids(seed):
        first = env.reset(seed=seed)[1]["episode_id"]
        return [first] + [env.reset()[1]["episode_id"] for _ in range(29)]

    a, b, c = ids(5), ids(5), ids(6)
    assert a == b and a != c
    assert sorted(a[:15]) == sorted(hand_dataset.ids) == sorted(a[15:])


def test_seeded_resets_reproduce_observations_and_rewards(hand_dataset):
    def rollout(env, seed):
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(seed)
        trace = [obs["signals"].copy(), obs["elapsed"].copy()]
        for _ in range(200):
            action = 0 if env.np_random.random() < 0.8 else env.action_space.sample()
            obs, reward, terminated, _, info = env.step(action)
            trace += [obs["signals"].copy(), reward, info["episode_id"]]
            if terminated:
                obs, _ = env.reset()
        return trace

    first = rollout(make_env(hand_dataset), 11)
    again = rollout(make_env(hand_dataset), 11)
    assert len(first) == len(again)
    for x, y in zip(first, again, strict=True):
        np.testing.assert_array_equal(x, y)


def test_observations_are_fresh_arrays(hand_dataset):
    env = make_env(hand_dataset)
    obs, _ = env.reset(seed=0)
    obs["signals"][:] = 99.0  # a caller may scribble on what it was given
    nxt, *_ = env.step(0)
    assert np.abs(nxt["signals"]).max() < 99.0
