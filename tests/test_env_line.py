"""CollarScrewLine-v0: pin-level costs, retries, masks, and the checkers."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import collar_gym  # noqa: F401  (registers the environments)
from collar_gym.costs import DEFAULT_COSTS, DEFAULT_LINE_COSTS, LineCosts
from collar_gym.data import SAMPLE_PERIOD
from collar_gym.envs import retry_plan
from collar_gym.preprocessing import first_contact_index
from collar_gym.simulation import SimParams
from tests.support.artifacts import contact_dataset

ENV_ID = "collar_gym:CollarScrewLine-v0"
SB3_SHAPE_ADVICE = "Your observation signals has an unconventional shape"


def test_single_attempt_matrix_is_derived_from_the_line_constants():
    assert DEFAULT_LINE_COSTS.single_attempt_matrix().tolist() == [
        [0.0, 2.0, 2.0], [5.0, 0.0, 0.5], [10.0, 3.0, 0.0],
    ]  # fmt: skip
    assert np.array_equal(DEFAULT_COSTS.matrix, DEFAULT_LINE_COSTS.single_attempt_matrix())
    dearer = LineCosts(retry_value=3.0).single_attempt_matrix()
    assert dearer[0, 1] == 3.5 and dearer[1, 0] == 3.5  # a dearer retry: false alarms cost more
    with pytest.raises(ValueError, match="collar_cost"):
        LineCosts(collar_cost=-1)


def test_checkers_pass(small_dataset):
    env = gym.make(ENV_ID, dataset=small_dataset, window=16, stride=7)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=SB3_SHAPE_ADVICE)
        sb3_check_env(env.unwrapped)


def _play(env, actions_for):
    """Play one pin; ``actions_for(step, info) -> action``; return total reward and infos."""
    total, infos, k = 0.0, [], 0
    _, info = env.reset(options=actions_for.options)
    done = False
    while not done:
        _, reward, done, truncated, info = env.step(actions_for(k, info))
        total += reward
        infos.append(info)
        k += 1
    return total, infos


def test_abort_then_accept_costs_by_hand(small_dataset):
    mounted = [e for e in small_dataset if e.label == 0]
    first, retry = mounted[0], mounted[1]
    env = gym.make(ENV_ID, dataset=small_dataset, split="all", window=8, stride=10).unwrapped

    def act(k, info):
        # two waits, then abort as "jammed"; then wait to the end of the retry
        return 3 if k == 2 else 0

    act.options = {"episode": first.id, "retries": [retry.id]}
    total, infos = _play(env, act)
    aborted = next(i for i in infos if i["attempt_ended"])
    assert aborted["attempt_episode_id"] == first.id and aborted["verdict"] == "jammed"
    end = infos[-1]
    assert end["attempt_episode_id"] == retry.id and not end["committed"]
    assert [a["attempt_episode_id"] for a in end["attempts"]] == [first.id, retry.id]
    # by hand: attempt 1 watched 20 samples, collar 0.5 and the jam procedure 0.5;
    # attempt 2 runs to its end (time), collar 0.5, nothing else
    c = DEFAULT_LINE_COSTS
    expected = (
        c.time_cost * 20 * SAMPLE_PERIOD + 0.5 + 0.5
        + c.time_cost * retry.duration + 0.5
    )  # fmt: skip
    assert -total == pytest.approx(expected)
    assert end["manual_rework"] is False


def test_aborting_everything_goes_to_manual_rework(small_dataset):
    env = gym.make(ENV_ID, dataset=small_dataset, window=8, stride=50).unwrapped
    env.reset(seed=3)
    total, done, ended = 0.0, False, 0
    while not done:
        action = 2 if env.action_masks()[2] else 0
        _, reward, done, _, info = env.step(action)
        total += reward
        ended += info["attempt_ended"]
    assert ended == DEFAULT_LINE_COSTS.max_aborts and info["manual_rework"]
    assert info["cost_rework"] == DEFAULT_LINE_COSTS.manual_rework_cost
    # at least K collars and the rework: dearer than accepting every attempt could be
    assert -total > DEFAULT_LINE_COSTS.max_aborts * 0.5 + 8.0


def test_masks_hold_verdicts_until_first_contact(small_dataset):
    env = gym.make(ENV_ID, dataset=small_dataset, window=8, stride=1).unwrapped
    env.reset(seed=0)
    masks = [env.action_masks()]
    for _ in range(12):
        env.step(0)
        masks.append(env.action_masks())
    # the fixture's first contact is at sample 10
    assert not masks[0][1:].any() and masks[0][0]
    assert masks[10].all() and masks[12].all() and not masks[9][1:].any()


def test_without_the_event_masks_wait_for_the_detected_contact():
    # recorded data has no first_contact event: the masks and the rules' readiness use the
    # contact the forces show (free air until sample 40 in these episodes)
    data = contact_dataset()
    assert not data[0].events and first_contact_index(data[0]) == 40
    env = gym.make(ENV_ID, dataset=data, split="all", window=8, stride=1).unwrapped
    env.reset(seed=0, options={"episode": 0})
    masks = [env.action_masks()]
    for _ in range(41):
        env.step(0)
        masks.append(env.action_masks())
    assert not any(m[1:].any() for m in masks[:40]) and masks[40].all() and masks[41].all()


def test_bad_retries_are_refused_at_reset(small_dataset):
    env = gym.make(ENV_ID, dataset=small_dataset, split="all").unwrapped
    for retries, message in (
        (["no-such-id"], r"options\['retries'\] holds 'no-such-id': expected an integer position"),
        ([1.5], r"options\['retries'\] holds 1.5"),
        ("x0001", r"options\['retries'\]='x0001': expected a list of recorded attempts"),
        (5, r"options\['retries'\]=5: expected a list"),
    ):
        with pytest.raises(ValueError, match=message):
            env.reset(options={"episode": 0, "retries": retries})
    env.reset(options={"episode": 0, "retries": ["x0003", 4]})  # ids and positions
    _, _, _, _, info = env.step(2)
    assert info["episode_id"] == "x0003"
    with pytest.raises(ValueError, match="expected a LineCosts or None"):
        gym.make(ENV_ID, dataset=small_dataset, line_costs="x")
    with pytest.raises(ValueError, match="reward_scale must be a positive number, got '2'"):
        gym.make(ENV_ID, dataset=small_dataset, reward_scale="2")


def test_reward_scale_and_jam_damage(small_dataset):
    jam = next(e for e in small_dataset if e.label == 2)
    onset = 0.5
    jam.events["jam_onset"] = onset
    try:
        env = gym.make(ENV_ID, dataset=small_dataset, split="all", window=8, stride=5,
                       reward_scale=0.1).unwrapped  # fmt: skip
        env.reset(options={"episode": jam.id})
        _, reward, done, _, info = env.step(1)  # accept the jam at once: it runs to the end
        c = DEFAULT_LINE_COSTS
        cost = c.time_cost * jam.duration + 0.5 + 12.0 + c.damage_cost * (jam.duration - onset)
        assert done and reward == pytest.approx(-0.1 * cost)
        assert info["cost_defect"] == 12.0
    finally:
        del jam.events["jam_onset"]


def test_retry_plan_is_fixed_for_a_seed():
    ids = [f"e{i}" for i in range(10)]
    assert retry_plan(ids, 4) == retry_plan(ids, 4) != retry_plan(ids, 5)
    assert all(len(r) == DEFAULT_LINE_COSTS.max_aborts - 1 for r in retry_plan(ids, 4))


def test_simulated_source_retries_with_fresh_attempts(small_dataset):
    short = SimParams(alignment_duration=0.5, screw_angle=40.0, backspin_max_angle=60.0, settle=0.2)
    env = gym.make(ENV_ID, source="sim", dataset=small_dataset, sim_params=short, window=8,
                   stride=60).unwrapped  # fmt: skip
    env.reset(seed=1)
    seen, done = [], False
    while not done:
        action = 2 if env.action_masks()[2] else 0
        _, _, done, _, info = env.step(action)
        if info["attempt_ended"]:
            seen.append(info["attempt_episode_id"])
    assert len(seen) == 3 and len(set(seen)) == 3
    with pytest.raises(
        ValueError, match=r"options\['retries'\] picks a recorded episode: use source='replay'"
    ):
        env.reset(options={"retries": [0]})


def test_single_attempt_costs_are_refused(small_dataset):
    with pytest.raises(TypeError, match="time_cost.*line_costs"):
        gym.make(ENV_ID, dataset=small_dataset, time_cost=0.1)


def test_sync_vector_env_steps_each_copy_as_alone(small_dataset):
    kwargs = dict(dataset=small_dataset, split="all", window=8, stride=25)
    envs = gym.make_vec(ENV_ID, num_envs=2, **kwargs)
    assert isinstance(envs, gym.vector.SyncVectorEnv)  # no native vector entry point
    alone = [gym.make(ENV_ID, **kwargs) for _ in range(2)]
    obs, infos = envs.reset(seed=5)
    expected = [env.reset(seed=5 + i) for i, env in enumerate(alone)]
    ended = [False, False]
    rng = np.random.default_rng(0)
    pins = 0
    for _ in range(120):
        for i, (single, info) in enumerate(expected):
            for key in single:
                np.testing.assert_array_equal(obs[key][i], single[key])
            assert infos["episode_id"][i] == info["episode_id"]
        actions = np.where(rng.random(2) < 0.8, 0, rng.integers(1, 4, size=2))
        obs, rewards, terminated, truncated, infos = envs.step(actions)
        for i, env in enumerate(alone):
            if ended[i]:  # next-step autoreset: this step resets the copy, reward 0
                single, info = env.reset()
                reward, done = 0.0, False
            else:
                single, reward, done, _, info = env.step(int(actions[i]))
            expected[i] = single, info
            assert rewards[i] == reward and terminated[i] == done and not truncated[i]
            ended[i] = done
            pins += done
    assert pins >= 10
    envs.close()


def _expected_rewards(env, pin: list[tuple[object, list[int]]], rework: bool) -> list[float]:
    """A pin's rewards by hand: each wait charges its stride of recording, the step that ends
    an attempt the rest of the attempt's :meth:`LineCosts.attempt_cost` (and the rework)."""
    c, dt, rewards = DEFAULT_LINE_COSTS, env.stride * SAMPLE_PERIOD, []
    for episode, actions in pin:
        waits = len(actions) - 1
        rewards += [-env.reward_scale * c.time_cost * dt] * waits
        verdict = actions[-1] - 1 if actions[-1] else 0
        onset = episode.events.get("jam_onset")
        terms = c.attempt_cost(episode.label, verdict, waits * dt, episode.duration, onset)
        rest = sum(terms.values()) - c.time_cost * waits * dt
        rewards.append(-env.reward_scale * rest)
    if rework:
        rewards[-1] -= env.reward_scale * c.manual_rework_cost
    return rewards


def test_reward_sequence_of_seeded_pins(small_dataset):
    """Two pins under fixed actions: one with a listed jam, abort, retry and early accept,
    one drawn by the seed that aborts every attempt into the rework."""
    by_label = {label: [e for e in small_dataset if e.label == label] for label in (0, 1, 2)}
    jam, failed, mounted = by_label[2][0], by_label[1][0], by_label[0][2]
    jam.events["jam_onset"] = 0.2  # before the abort: the jam's attempt pays damage
    try:
        env = gym.make(ENV_ID, dataset=small_dataset, split="all", window=8, stride=10,
                       reward_scale=0.5).unwrapped  # fmt: skip
        first = [(jam, [0, 0, 0, 3]), (failed, [0, 2]), (mounted, [0, 0, 1])]
        env.reset(seed=7, options={"episode": jam.id, "retries": [failed.id, mounted.id]})
        rewards, ended, damage = [], [], []
        for _, actions in first:
            for a in actions:
                _, reward, done, _, info = env.step(a)
                rewards.append(reward)
                damage.append(info["cost_damage"])
        assert done and not info["manual_rework"] and info["attempt"] == 2
        assert rewards == pytest.approx(_expected_rewards(env, first, False), rel=1e-12)
        assert damage[3] == pytest.approx(
            DEFAULT_LINE_COSTS.damage_cost * (3 * env.stride * SAMPLE_PERIOD - 0.2)
        )
        assert sum(damage) == damage[3]
        env.reset(seed=11)
        actions, rewards, done = [0, 0, 2] * DEFAULT_LINE_COSTS.max_aborts, [], False
        for a in actions:
            assert not done
            _, reward, done, _, info = env.step(a)
            rewards.append(reward)
            if info["attempt_ended"]:
                ended.append(next(e for e in small_dataset if e.id == info["attempt_episode_id"]))
        assert done and info["manual_rework"]
        second = [(e, [0, 0, 2]) for e in ended]
        assert rewards == pytest.approx(_expected_rewards(env, second, True), rel=1e-12)
        assert -sum(rewards) / env.reward_scale == pytest.approx(
            sum(a["cost"] for a in info["attempts"]) + DEFAULT_LINE_COSTS.manual_rework_cost
        )
    finally:
        del jam.events["jam_onset"]


def test_unknown_reset_options_are_refused(small_dataset):
    env = gym.make(ENV_ID, dataset=small_dataset, window=8, stride=25).unwrapped
    env.reset(seed=0)
    with pytest.raises(
        ValueError,
        match=r"unknown reset option\(s\) 'retry': the accepted ones are 'episode', 'retries'$",
    ):
        env.reset(options={"episode": 0, "retry": [1, 2]})
    with pytest.raises(RuntimeError, match="call reset"):  # refused: no pin is worked on
        env.step(0)
    env.reset(options={"episode": 0, "retries": [1]})  # the documented ones still work


def test_masks_and_at_end_before_the_first_reset_say_so(small_dataset):
    env = gym.make(ENV_ID, dataset=small_dataset, window=8, stride=25).unwrapped
    with pytest.raises(RuntimeError, match=r"^action_masks\(\) needs an episode .*call reset"):
        env.action_masks()
    with pytest.raises(RuntimeError, match=r"^at_end needs an episode .*call reset"):
        _ = env.at_end
    env.reset(seed=0)
    assert env.action_masks()[0] and env.at_end is False
