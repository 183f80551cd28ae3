"""CollarScrew-v0 with the live MuJoCo simulator, on a short protocol."""

from __future__ import annotations

import copy
import dataclasses
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils import seeding
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from collar_gym import simulation
from collar_gym.costs import DEFAULT_COSTS
from collar_gym.data import CHANNELS, CLASSES, FT_CHANNELS, PHASES
from collar_gym.envs.collar_screw import CollarScrewEnv

#: A protocol of about 10 s (830 samples) instead of about 60 s.
SHORT = simulation.SimParams(
    alignment_duration=0.5, screw_angle=40.0, backspin_max_angle=60.0, settle=0.2
)
FT = [CHANNELS.index(c) for c in FT_CHANNELS]


def make_env(small_dataset, **kwargs) -> CollarScrewEnv:
    return CollarScrewEnv(source="sim", dataset=small_dataset, sim_params=SHORT, **kwargs)


def test_checkers_pass_without_warnings(small_dataset):
    env = gym.make("collar_gym:CollarScrew-v0", source="sim", dataset=small_dataset,
                   sim_params=SHORT, window=16, stride=100)  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)
        warnings.filterwarnings("ignore", message="Your observation signals has an unconventional")
        sb3_check_env(env.unwrapped)


def test_observations_are_the_simulated_samples_normalised(small_dataset):
    env = make_env(small_dataset, window=8, stride=5)
    obs, info = env.reset(seed=7)
    # the same conditions, drawn from the same seed, simulated in one go
    rng, _ = seeding.np_random(7)
    episode = simulation.Simulator(SHORT).run(simulation.Conditions.sample(rng, SHORT))
    z = (episode.signals[:, FT] - env.mean) / env.std
    np.testing.assert_allclose(obs["signals"][-1], z[0], rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(obs["signals"][:-1], 0.0)
    for _ in range(1, 30):
        obs, reward, terminated, _, info = env.step(0)
        assert not terminated
    # 29 waits of 5 samples: 146 samples seen, the newest at index 145
    np.testing.assert_allclose(obs["signals"], z[138:146], rtol=1e-4, atol=1e-4)
    assert info["elapsed"] == pytest.approx(145 * SHORT.period)
    assert obs["elapsed"][0] == pytest.approx(145 * SHORT.period)
    assert reward == pytest.approx(-DEFAULT_COSTS.time_cost * 5 * SHORT.period)
    _, reward, terminated, _, info = env.step(2)
    assert terminated and info["outcome"] == episode.outcome.value
    verdict = DEFAULT_COSTS.matrix[episode.label, 1]
    onset = episode.events.get("jam_onset")
    damage = (
        0.0 if onset is None else DEFAULT_COSTS.damage_cost * max(0.0, 145 * SHORT.period - onset)
    )
    assert info["cost_verdict"] == verdict and info["cost_damage"] == pytest.approx(damage)
    assert reward == pytest.approx(-(verdict + damage))


def test_end_of_the_simulation_is_an_accepted_mounted(small_dataset):
    env = make_env(small_dataset, stride=64)
    env.reset(seed=1)
    steps, terminated = 0, False
    while not terminated:
        _, _, terminated, truncated, info = env.step(0)
        steps += 1
        assert not truncated
    assert info["verdict"] == "mounted" and info["committed"] is False
    assert info["outcome"] in CLASSES
    assert info["cost_verdict"] == DEFAULT_COSTS.matrix[CLASSES.index(info["outcome"]), 0]
    assert 10 < steps < 20  # about 830 samples in strides of 64, plus the final wait
    assert info["decision_time"] > 9.0


def test_elapsed_is_the_played_episode_s_clock_under_time_jitter(small_dataset):
    jittered = dataclasses.replace(SHORT, time_jitter=0.003)
    env = CollarScrewEnv(source="sim", dataset=small_dataset, sim_params=jittered, stride=37)
    env.reset(seed=3)
    elapsed, terminated = [], False
    while not terminated:
        _, _, terminated, _, info = env.step(0)
        elapsed.append(info["elapsed"])
    time = env.played_episode().time
    newest = np.minimum(np.arange(1, len(elapsed)) * 37, len(time) - 1)  # after each wait
    np.testing.assert_array_equal(elapsed[:-1], time[newest])  # it was the nominal clock
    assert info["decision_time"] == time[-1] and info["cost_time"] == 0.0


def test_seeded_resets_reproduce_episodes(small_dataset):
    def rollout(seed):
        env = make_env(small_dataset, stride=50)
        obs, info = env.reset(seed=seed)
        trace = [info["episode_id"], obs["signals"]]
        for action in [0, 0, 0, 1, 0, 0, 3, 0, 0, 0, 0, 2]:
            obs, reward, terminated, _, info = env.step(action)
            trace += [obs["signals"], reward]
            if terminated:
                obs, info = env.reset()
                trace += [info["episode_id"], obs["signals"]]
        return trace

    first, again, other = rollout(3), rollout(3), rollout(4)
    for x, y in zip(first, again, strict=True):
        np.testing.assert_array_equal(x, y)
    assert first[0] != other[0]


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_a_copy_mid_attempt_goes_on_as_the_original(small_dataset, how):
    env = make_env(small_dataset, stride=25)
    env.reset(seed=1)
    for _ in range(3):
        env.step(0)
    clone = copy.deepcopy(env) if how == "deepcopy" else pickle.loads(pickle.dumps(env))
    for _ in range(5):
        (a, ra, *_), (b, rb, *_) = env.step(0), clone.step(0)
        np.testing.assert_array_equal(a["signals"], b["signals"])
        assert ra == rb
    live, twin = env._source.live, clone._source.live
    assert not np.shares_memory(live._qpos, twin._qpos)
    assert np.shares_memory(twin._qpos, twin.data.qpos)


def test_phases_follow_the_protocol(small_dataset):
    env = make_env(small_dataset, stride=1)
    _, info = env.reset(seed=2)
    seen = {0: info["phase"]}  # newest sample's index -> its phase, as info reports it
    terminated = False
    while not terminated:
        _, _, terminated, _, info = env.step(0)
        if not terminated:
            seen[round(info["elapsed"] / SHORT.period)] = info["phase"]
    assert len(seen) > 800 and list(dict.fromkeys(seen.values())) == list(PHASES)
    # the phase of the newest sample, as replay reports it, also at each phase's first sample
    recorded = env.played_episode().phases
    assert [PHASES.index(p) for p in seen.values()] == recorded[list(seen)].tolist()


@pytest.mark.render
def test_sim_frame_is_the_scene_of_the_attempt(small_dataset):
    env = make_env(small_dataset, render_mode="rgb_array", stride=100)
    env.reset(seed=0)
    try:
        first = env.render()
    except simulation.RenderUnavailable as error:
        pytest.skip(str(error))
    # the same attempt simulated apart, rendered by MuJoCo at the same samples
    rng, _ = seeding.np_random(0)
    live = simulation.Simulator(SHORT).start(simulation.Conditions.sample(rng, SHORT))
    live.step()
    assert first.shape == (360, 480, 3) and first.dtype == np.uint8
    np.testing.assert_array_equal(first, live.render())
    assert len(np.unique(first.reshape(-1, 3), axis=0)) > 100  # a shaded scene, not a flat image
    for _ in range(3):
        env.step(0)
    for _ in range(300):
        live.step()
    later = env.render()
    np.testing.assert_array_equal(later, live.render())
    changed = (later != first).any(axis=2).mean()
    assert changed > 0.05, changed  # the collar has moved in 3.6 s
    env.step(1)  # a verdict: the simulator then plays the rest of the attempt out
    # deciding takes no time: the scene shown is the one of the decision, not the attempt's end
    np.testing.assert_array_equal(env.render(), later)
    live.finish()
    assert not np.array_equal(live.render(), later)


@pytest.mark.render
def test_checker_renders_the_sim_source(small_dataset):
    env = gym.make("collar_gym:CollarScrew-v0", source="sim", dataset=small_dataset,
                   sim_params=SHORT, window=16, stride=200, render_mode="rgb_array")  # fmt: skip
    try:
        env.reset(seed=0)
        env.render()
    except simulation.RenderUnavailable as error:
        pytest.skip(str(error))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


def test_played_episode_leaves_a_running_attempt_running(small_dataset):
    """Reading the whole attempt mid-way plays a copy out: the agent's attempt goes on, and
    ends, rewards included, as the same attempt does where nobody looked."""

    def rollout(peek_at: int | None) -> tuple:
        env = make_env(small_dataset, stride=100)
        env.reset(seed=1)
        trace, peeked, terminated = [], None, False
        while not terminated:
            if len(trace) == peek_at:
                peeked = env.played_episode()
                assert not env.at_end  # the attempt still runs
            obs, reward, terminated, _, info = env.step(0)
            trace.append((obs["signals"], reward, info["elapsed"]))
        assert info["committed"] is False  # it ran to its end, not to the peek
        return trace, peeked, env.played_episode(), info

    alone, _, whole, end = rollout(None)
    trace, peeked, played, peek_end = rollout(3)
    assert len(trace) == len(alone) > 5
    for (a, ra, ea), (b, rb, eb) in zip(alone, trace, strict=True):
        np.testing.assert_array_equal(a, b)
        assert ra == rb and ea == eb
    assert peek_end["decision_time"] == end["decision_time"]
    assert peek_end["outcome"] == end["outcome"] == peeked.outcome.value
    for episode in (peeked, played):  # the copy's play-out is the attempt's own
        np.testing.assert_array_equal(episode.signals, whole.signals)
        assert episode.events == whole.events and episode.id == whole.id


def test_split_is_checked_for_the_live_source_too(small_dataset):
    from collar_gym.envs.collar_screw_line import CollarScrewLineEnv

    with pytest.raises(ValueError, match="unknown split 'bogus': expected 'train', 'test' or"):
        make_env(small_dataset, split="bogus")
    with pytest.raises(ValueError, match="unknown split 12"):
        CollarScrewLineEnv(source="sim", dataset=small_dataset, sim_params=SHORT, split=12)
    assert make_env(small_dataset, split="test").source == "sim"


def test_the_live_source_s_accessors_before_the_first_reset(small_dataset):
    env = make_env(small_dataset)
    for read in (lambda: env.at_end, lambda: env.in_contact, env.played_episode):
        with pytest.raises(RuntimeError, match=r"needs an episode .*call reset\(\) first"):
            read()
    assert env.episode is None
