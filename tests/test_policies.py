"""Each policy on hand-made episodes whose correct decisions are worked out by hand."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from agents.common import Belief
from agents.common.stream import StreamSpec, StreamState
from agents.evaluation import run_policy, summarise
from agents.policies.baselines import AlwaysMountedPolicy, FullLengthPolicy
from agents.policies.cost_aware import CostAwarePolicy, WaitingCost
from agents.policies.oracle import OraclePolicy
from agents.policies.threshold import ThresholdPolicy
from agents.traces import record_traces
from collar_gym.costs import DEFAULT_COSTS
from collar_gym.data import SAMPLE_PERIOD, Dataset
from tests.support.agents import (
    LENGTH,
    REVEAL,
    LevelScorer,
    level_dataset,
    level_env,
    reveal_step_time,
)

END = (LENGTH - 1) * SAMPLE_PERIOD


@pytest.fixture
def env():
    e = level_env()
    yield e
    e.close()


def by_class(results):
    return {r.episode_id: r for r in results}


def test_threshold_commits_after_k_confident_steps(env):
    for k in (1, 2):
        results = run_policy(env, ThresholdPolicy(Belief(LevelScorer), threshold=0.9, k=k))
        for r in results:
            assert r.verdict == r.label
            assert r.decision_time == pytest.approx(reveal_step_time(k))
            assert r.cost_verdict == 0.0
            assert r.cost_time == pytest.approx(0.005 * r.decision_time)
            onset = REVEAL * SAMPLE_PERIOD
            assert r.cost_damage == pytest.approx(
                0.1 * (r.decision_time - onset) if r.label == 2 else 0.0
            )


def test_no_verdict_before_the_belief_rests_on_evidence(env):
    # the vague belief (0.6 mounted) passes a 0.5 threshold, but it rests on nothing yet
    results = run_policy(env, ThresholdPolicy(Belief(LevelScorer), threshold=0.5, k=1))
    assert all(r.decision_time == pytest.approx(reveal_step_time(1)) for r in results)
    assert all(r.verdict == r.label for r in results)


def test_threshold_never_confident_decides_at_end_or_accepts(env):
    # a threshold no belief reaches: the verdict comes at the last step from the top class
    results = run_policy(env, ThresholdPolicy(Belief(LevelScorer), threshold=1.0, k=1))
    assert all(r.decision_time == pytest.approx(END) and r.verdict == r.label for r in results)
    unbound = ThresholdPolicy(Belief(LevelScorer), threshold=1.0, decide_at_end=False)
    assert all(r.verdict == 0 for r in run_policy(env, unbound))


def test_full_length_scores_once_at_the_end(env):
    scorers = []

    def factory():
        scorers.append(LevelScorer())
        return scorers[-1]

    results = run_policy(env, FullLengthPolicy(Belief(factory)))
    assert all(r.verdict == r.label and r.decision_time == pytest.approx(END) for r in results)
    assert len(scorers) == len(results) and all(s.calls == 1 for s in scorers)
    bayes = FullLengthPolicy(Belief(LevelScorer), DEFAULT_COSTS)
    assert bayes.name == "full_length_bayes"
    assert [r.verdict for r in run_policy(env, bayes)] == [r.verdict for r in results]


def test_always_mounted_and_oracle(env):
    always = run_policy(env, AlwaysMountedPolicy())
    assert all(r.verdict == 0 and r.decision_time == pytest.approx(END) for r in always)
    oracle = run_policy(env, OraclePolicy())
    assert all(r.verdict == r.label and r.decision_time == 0.0 and r.cost == 0.0 for r in oracle)
    at_onset = run_policy(env, OraclePolicy(at_onset=True))
    for r in at_onset:
        assert r.verdict == r.label
        assert r.decision_time == pytest.approx(reveal_step_time(1) if r.label == 2 else END)


def test_onsets_are_on_the_environment_clock_when_a_recording_starts_late():
    """Events are on an episode's own clock; elapsed and decision times count from its first
    sample: a recording that starts at 5 s decides and scores as one that starts at 0."""

    def figures(shift: float):
        episodes = [
            replace(e, time=e.time + shift, events={k: v + shift for k, v in e.events.items()})
            for e in level_dataset()
        ]
        env = level_env(Dataset(episodes))
        belief = Belief(LevelScorer)
        traces = record_traces(env, belief)
        oracle = run_policy(env, OraclePolicy(at_onset=True))
        threshold = summarise(run_policy(env, ThresholdPolicy(belief, threshold=0.9, k=1)))
        onsets = [t.onset for t in traces if t.label == 2]
        delay = threshold["jam_onset_delay"]
        return onsets, [x for r in oracle for x in (r.decision_time, r.cost)], delay

    onsets, oracle, delay = figures(0.0)
    assert onsets == [pytest.approx(REVEAL * SAMPLE_PERIOD)] * 4
    late = figures(5.0)
    assert late[0] == pytest.approx(onsets) and late[1] == pytest.approx(oracle)
    assert late[2] == pytest.approx(delay)


def test_cost_aware_waits_while_vague_and_aborts_jams_at_once(env):
    belief = Belief(LevelScorer)
    waiting = WaitingCost.from_traces(record_traces(env, belief))
    results = run_policy(env, CostAwarePolicy(belief, waiting))
    for r in results:
        assert r.verdict == r.label
        assert r.decision_time >= reveal_step_time(1) - 1e-9  # never on the vague belief
        if r.label == 2:  # 0.995 sure of a jam: waiting only adds damage
            assert r.decision_time == pytest.approx(reveal_step_time(1))


def test_waiting_cost_table_by_hand():
    from agents.traces import BeliefTrace

    # one mounted episode, steps every 1 s: vague, vague, confident mounted
    proba = np.array([[0.6, 0.25, 0.15], [0.6, 0.25, 0.15], [0.995, 0.003, 0.002]])
    trace = BeliefTrace("a", 0, np.array([0.0, 1.0, 2.0]), proba, duration=2.0)
    w = WaitingCost.from_traces([trace], time_bin=10.0, shrinkage=0.0)
    # the vague Bayes verdict is "jammed" (0.6·2 + 0.25·0.5 = 1.325 < 1.65 < 2.75): cost 2 on a
    # mounted episode; the confident one is "mounted": cost 0. The 0.3 s horizon rounds up to 1 step.
    assert w.step_seconds == 1.0 and w.horizons[0] == 1
    vague_group = int(WaitingCost.group(proba[0]))
    # one step on: vague -> vague (2) and vague -> confident (0), each after 1 s of waiting
    # (0.005); two steps: both reach the confident step, after 2 s and (clamped at the end) 1 s
    assert w.table[0, vague_group, :2] == pytest.approx([1.005, 0.0075])
    # longer horizons clamp at the end like the second: the least is 0.0075
    assert w.expected(0.0, proba[0]) == pytest.approx(0.0075)


def test_waiting_cost_counts_damage_after_onset():
    from agents.traces import BeliefTrace

    # a jam whose onset is at 1 s, confidently called from the start: waiting only adds damage
    proba = np.tile([0.001, 0.001, 0.998], (4, 1))
    trace = BeliefTrace("j", 2, np.array([0.0, 1.0, 2.0, 3.0]), proba, duration=3.0, onset=1.0)
    w = WaitingCost.from_traces([trace], time_bin=10.0, shrinkage=0.0)
    group = int(WaitingCost.group(proba[0]))
    # horizon 1 from t = 0, 1, 2 (t = 3 is clamped: no wait): damage 0, 0.1, 0.1, 0; time 0.005 x 1, 1, 1, 0
    assert w.table[0, group, 0] == pytest.approx((0.005 + 0.105 + 0.105 + 0.0) / 4)


def test_predict_handles_a_batch_like_single_observations():
    from stable_baselines3.common.vec_env import DummyVecEnv

    venv = DummyVecEnv([level_env, level_env])
    venv.set_options([{"episode": 0}, {"episode": 8}])
    batch = venv.reset()
    policy = ThresholdPolicy(Belief(LevelScorer), threshold=0.9, k=2, env=venv)
    # each environment's own policy, bound to it, on its single observations
    singles = [ThresholdPolicy(Belief(LevelScorer), threshold=0.9, k=2, env=e) for e in venv.envs]
    batch_state, single = None, [None, None]
    for step in range(12):
        actions, batch_state = policy.predict(
            batch, batch_state, episode_start=np.array([step == 0] * 2)
        )
        for i in range(2):
            obs = {key: value[i] for key, value in batch.items()}
            action, single[i] = singles[i].predict(obs, single[i])
            assert action == actions[i]
        assert isinstance(actions, np.ndarray) and actions.shape == (2,)
        if actions.any():
            break
        batch, *_ = venv.step(np.zeros(2, dtype=np.int64))
    # episode 0 mounted, episode 8 jammed, both at the 2nd confident step
    assert list(actions) == [1, 3]
    venv.close()


def test_a_policy_binds_a_subprocess_vector_env_as_an_in_process_one():
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    results = {}
    for kind in (DummyVecEnv, SubprocVecEnv):
        for make in (
            lambda e: ThresholdPolicy(Belief(LevelScorer), env=e),
            lambda e: OraclePolicy(env=e),
        ):
            venv = kind(
                [level_env, level_env],
                **({"start_method": "fork"} if kind is SubprocVecEnv else {}),
            )
            venv.seed(0)
            policy = make(venv)
            rewards, lengths = evaluate_policy(
                policy, venv, n_eval_episodes=6, return_episode_rewards=True
            )
            results.setdefault(policy.name, []).append((np.round(rewards, 6).tolist(), lengths))
            venv.close()
    for name, (in_process, subprocess) in results.items():
        assert in_process == subprocess, name


def test_a_batch_for_a_policy_bound_to_one_env_is_refused(env):
    policy = OraclePolicy(env=env)
    obs, _ = env.reset(options={"episode": 0})
    batch = {k: np.stack([v, v]) for k, v in obs.items()}
    with pytest.raises(ValueError, match=r"environment 1 of a batch, but .* is one environment"):
        policy.predict(batch)
    assert policy.predict(obs)[0] in range(4)  # its own environment's observation


def test_a_state_not_passed_back_is_named(env):
    policy = ThresholdPolicy(Belief(LevelScorer), threshold=0.99, k=5, env=env)
    obs, _ = env.reset(options={"episode": 0})
    policy.predict(obs)
    for _ in range(3):
        obs, *_ = env.step(0)
    with pytest.raises(ValueError, match="pass back the state predict returned"):
        policy.predict(obs)


def test_a_stream_state_keeps_its_samples_without_copying_them_each_step():
    spec = StreamSpec(np.full(2, 1.0), np.full(2, 2.0), 0.01, ("a", "b"))
    raw = np.arange(2000, dtype=np.float32).reshape(1000, 2)
    state, blocks = StreamState(), []
    assert state.stream().shape == (0, 0)
    for n in range(7, 1001, 7):  # 7 new samples a step, in a 10-sample window
        window = (raw[max(0, n - 10) : n] - 1.0) / 2.0
        blocks.append(state.update(spec, window, (n - 1) * spec.period))
        stream = state.stream()
        np.testing.assert_array_equal(stream, raw[:n])
        assert not stream.flags.writeable
    np.testing.assert_array_equal(np.concatenate(blocks), raw[:994])
    before = state.stream()
    state.update(spec, (raw[990:1000] - 1.0) / 2.0, 999 * spec.period)
    # a view of one buffer, not a new copy of the whole stream, and the earlier view unchanged
    assert np.shares_memory(before, state.stream())
    np.testing.assert_array_equal(before, raw[:994])


def test_recording_traces_shows_its_progress(env):
    lines: list[str] = []
    traces = record_traces(env, Belief(LevelScorer), progress=lines.append)
    n = len(traces)
    counts = [int(line.split()[3].split("/")[0]) for line in lines]
    assert 2 <= len(lines) <= 6 and counts == sorted(set(counts)) and counts[-1] == n, lines
    assert lines[-1].startswith(f"  beliefs recorded on {n}/{n} episodes (")
