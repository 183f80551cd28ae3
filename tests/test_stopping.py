"""Stopping rules on belief traces, their costs, and the same costs through CollarScrewLine-v0."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest

from agents.batched import run_pins
from agents.rl_line import HISTORY, make_line_env
from agents.scoring import score
from agents.stopping import (
    AbortAtContact,
    AlwaysMounted,
    CostAware,
    Formulation,
    JamsFirst,
    Oracle,
    OracleAtEnd,
    Scheduled,
    Threshold,
    decide,
    decision_times,
    expected_pins,
    fit_rules,
    retry_positions,
)
from agents.trace_arrays import STRIDE, step_samples, trace_arrays
from classifiers.stream_features import BLOCK
from classifiers.streaming import TrainSettings, train_model
from collar_gym.costs import DEFAULT_LINE_COSTS
from collar_gym.envs import retry_plan
from tests.support.artifacts import contact_dataset

FAST = TrainSettings(epochs=2, hidden=8, batch=64)


@pytest.fixture
def traces(small_dataset):
    model = train_model(small_dataset, "ft", FAST)
    return trace_arrays(list(small_dataset), model=model, temperature=0.5)


def test_step_grid_matches_the_environment():
    assert step_samples(60, STRIDE).tolist() == [1, 26, 51, 60]
    assert step_samples(51, STRIDE).tolist() == [1, 26, 51]


def test_traces_know_contact_and_end(traces, small_dataset):
    e = small_dataset[0]
    # the fixture's first contact is at sample 10: the first step (1 sample) is before it
    assert not traces.ready[0, 0] and traces.ready[0, 1]
    assert traces.times[0, traces.last[0]] == pytest.approx(e.duration)
    assert np.allclose(traces.cal.sum(-1), 1.0)


def test_rules_decide_where_they_should(traces):
    steps, verdicts = decide(AbortAtContact(2), traces)
    assert (steps == 1).all() and (verdicts == 2).all()
    steps, verdicts = decide(AlwaysMounted(), traces)
    assert (steps == traces.last).all() and (verdicts == 0).all()
    steps, verdicts = decide(Oracle(labels=traces.labels), traces)
    assert (verdicts == traces.labels).all()
    at_contact = steps
    steps, verdicts = decide(OracleAtEnd(traces.labels), traces)
    assert (steps == traces.last).all() and (verdicts == traces.labels).all()
    assert (at_contact < steps).all()
    # a threshold nobody reaches: the Bayes verdict at the end
    steps, _ = decide(Threshold(Formulation(), 1.0, 1), traces)
    assert (steps == traces.last).all()


def test_jams_first_commits_early_only_jams_and_the_rest_at_the_end(traces):
    three = traces.subset([0, 1, 2])
    scheduled = Scheduled(steps=np.array([2, 2, 2]), verdicts=np.array([0, 1, 2]))
    wrapped = JamsFirst(scheduled)
    assert wrapped.name == "scheduled_jams"
    steps, verdicts = decide(wrapped, three)
    assert verdicts.tolist() == [0, 1, 2]  # the rule's verdicts, ...
    assert steps.tolist() == [three.last[0], three.last[1], 2]  # ... all but the jam at the end
    steps, _ = decide(JamsFirst(scheduled, early=(0, 2)), three)
    assert steps.tolist() == [2, three.last[1], 2]


def test_pin_costs_by_hand(traces):
    f = Formulation("pin")
    n = len(traces)
    plan = np.tile(np.arange(n)[:, None], (1, 2))  # every retry is the same episode again
    # abort everything at contact: three attempts, each collar + procedure + time, then rework
    steps, verdicts = decide(AbortAtContact(1), traces)
    costs = f.pin_play(traces, verdicts, decision_times(traces, steps), plan).costs
    line = DEFAULT_LINE_COSTS
    t = traces.times[0, 1]
    procedure = np.where(
        traces.labels == 0,
        line.backoff_cost,
        np.where(traces.labels == 2, line.wrong_recovery_cost, 0.0),
    )
    expected = 3 * (line.time_cost * t + line.collar_cost + procedure) + line.manual_rework_cost
    assert np.allclose(costs, expected)
    # accepting everything: one attempt to its end
    steps, verdicts = decide(AlwaysMounted(), traces)
    costs = f.pin_play(traces, verdicts, decision_times(traces, steps), plan).costs
    defect = np.array([0.0, line.accepted_failure_cost, line.accepted_jam_cost])[traces.labels]
    assert np.allclose(costs, line.time_cost * traces.duration + line.collar_cost + defect)
    summary, expected = score(traces, steps, verdicts, f)
    assert summary["abort_rate"] == 0.0 and summary["mean_attempts"] == 1.0
    assert summary["manual_rework_rate"] == 0.0
    assert np.allclose(expected, costs)  # nothing is retried: every pin pays its own attempt


def _brute_force_pin_cost(own: np.ndarray, aborts: np.ndarray, rework: float) -> float:
    """The mean pin cost over every sequence of attempts (i, j1, j2, ...) of the set."""
    k_max, n = own.shape
    total = 0.0
    for sequence in itertools.product(range(n), repeat=k_max):
        cost, going = 0.0, True
        for k, a in enumerate(sequence):
            if going:
                cost += own[k, a]
                going = bool(aborts[k, a])
        total += cost + (rework if going else 0.0)
    return total / n**k_max


def test_expected_pins_is_the_mean_over_every_draw_of_the_retries():
    rng = np.random.default_rng(0)
    line = DEFAULT_LINE_COSTS
    own = rng.uniform(0.5, 3.0, (line.max_aborts, 5))
    aborts = rng.uniform(size=own.shape) < 0.5  # decisions that differ by attempt index
    expected = expected_pins(own, aborts, line)
    brute = _brute_force_pin_cost(own, aborts, line.manual_rework_cost)
    assert expected.costs.mean() == pytest.approx(brute, rel=1e-12)
    p = aborts.mean(axis=1)
    assert expected.mean_attempts == pytest.approx(1 + p[0] + p[0] * p[1])
    assert expected.manual_rework_rate == pytest.approx(p.prod())
    # the same decisions at every index: one row stands for all
    same = expected_pins(own[0], aborts[0], line)
    assert np.allclose(
        same.costs, expected_pins(np.tile(own[0], (3, 1)), np.tile(aborts[0], (3, 1)), line).costs
    )
    with pytest.raises(ValueError, match="expected 1 or max_aborts = 3"):
        expected_pins(own[:2], aborts[:2], line)


def test_expected_pins_gives_each_pin_its_influence():
    """A pin's value minus the mean is the derivative of the expected cost with respect to
    that pin's weight in the set (the delta method's influence), so the t interval of the
    values is the delta method's."""
    rng = np.random.default_rng(1)
    line = DEFAULT_LINE_COSTS
    own = rng.uniform(0.5, 3.0, (line.max_aborts, 7))
    aborts = (rng.uniform(size=own.shape) < 0.4).astype(float)
    values = expected_pins(own, aborts, line).costs

    def weighted(w: np.ndarray) -> float:
        m, p = own @ w / w.sum(), aborts @ w / w.sum()
        cont = line.manual_rework_cost
        for k in range(line.max_aborts - 1, -1, -1):
            cont = m[k] + p[k] * cont
        return cont

    base, eps = weighted(np.ones(7)), 1e-6
    for i in range(7):
        w = np.ones(7)
        w[i] += eps
        derivative = (weighted(w) - base) / eps * 7  # per unit of the pin's share
        assert values[i] - base == pytest.approx(derivative, rel=1e-4, abs=1e-6)


def test_expected_pins_is_the_mean_over_every_retry_plan_of_the_pin_play(traces):
    """For a rule (the same decision whatever the attempt's index) the expectation is the
    mean over every retry plan of :meth:`Formulation.pin_play`, the environment's charge."""
    f = Formulation("pin")
    subset = traces.subset([0, 1, 2, 18, 19, 26])  # mounted, not mounted and a jam
    steps, verdicts = decide(Oracle(subset.labels), subset)
    times = decision_times(subset, steps)
    assert 0 < (verdicts != 0).sum() < len(subset)  # some pins retried, some not
    n = len(subset)
    played = [
        f.pin_play(subset, verdicts, times, np.tile([j1, j2], (n, 1))).costs
        for j1, j2 in itertools.product(range(n), repeat=2)
    ]
    per_pin = np.mean(played, axis=0)  # each pin's expected cost given its first attempt
    expected = f.expected_pins(subset, verdicts, times)
    assert expected.costs.mean() == pytest.approx(per_pin.mean(), rel=1e-12)


def test_the_true_outcome_costs_more_at_the_end(traces):
    f = Formulation("pin")
    plan = retry_positions(traces, 3)
    per_pin, expected = {}, {}
    for rule in (Oracle(traces.labels), OracleAtEnd(traces.labels)):
        steps, verdicts = decide(rule, traces)
        times = decision_times(traces, steps)
        per_pin[rule.name] = f.pin_play(traces, verdicts, times, plan).costs
        expected[rule.name] = score(traces, steps, verdicts, f)[0]["mean_cost"]
    assert expected["oracle_at_end"] > expected["oracle"]
    # the same verdicts, later: an accepted attempt runs to its end either way, an aborted
    # one pays its time (and a jam its damage) up to the end
    later = per_pin["oracle_at_end"] - per_pin["oracle"]
    failed = traces.labels != 0  # the pin's first attempt is aborted
    np.testing.assert_allclose(later[~failed], 0.0, atol=1e-12)
    assert (later[failed] > 0).all()


def test_fitted_rules_and_the_abort_everything_baseline(traces):
    fitted = fit_rules(traces, Formulation("pin"))
    assert fitted.formulation.retry_value > 0
    assert set(fitted.rules) >= {
        "threshold",
        "cost_aware",
        "lsmc",
        "full_length",
        "abort_at_contact",
    }
    costs = {}
    for name, rule in fitted.rules.items():
        steps, verdicts = decide(rule, traces)
        costs[name] = score(traces, steps, verdicts, fitted.formulation)[0]["mean_cost"]
    # at the pin level aborting everything pays three collars and the manual rework
    assert costs["abort_at_contact"] > costs["always_mounted"]
    assert costs["abort_at_contact"] > DEFAULT_LINE_COSTS.manual_rework_cost


def test_trace_costs_equal_the_environment_costs(small_dataset, traces):
    """A rule played through CollarScrewLine-v0 pays what the trace scoring charges."""
    fitted = fit_rules(traces, Formulation("pin"))
    rule: CostAware = fitted.rules["cost_aware"]
    seed = 5
    plan_ids = retry_plan(traces.ids, seed)
    envs = [make_line_env(small_dataset, traces, 1.0, mask=False) for _ in range(4)]

    def act(obs, masks):
        cal = obs[:, 3 * (HISTORY - 1) : 3 * HISTORY]
        t = obs[:, 3 * HISTORY] * 60.0
        out = rule.step(None, None, cal, t, obs[:, -2] > 0.5, obs[:, -1] > 0.5)
        return np.where(out < 0, 0, out + 1)

    decided, played = run_pins(envs, [(e, plan_ids[i]) for i, e in enumerate(traces.ids)], act)
    first = [attempts[0] for attempts in decided]
    assert [a["episode"] for a in decided[0]] == [traces.ids[0], *plan_ids[0]][: len(decided[0])]
    assert [len(a) for a in decided] == played.attempts.tolist()
    steps, verdicts = decide(rule, traces)
    traced = fitted.formulation.pin_play(
        traces, verdicts, decision_times(traces, steps), retry_positions(traces, seed)
    )
    assert np.allclose(played.costs, traced.costs)
    assert played.attempts.tolist() == traced.attempts.tolist()
    assert played.manual_rework.tolist() == traced.manual_rework.tolist()
    assert [f["verdict"] for f in first] == verdicts.tolist()
    assert [f["step"] for f in first] == steps.tolist()
    assert np.allclose([f["time"] for f in first], decision_times(traces, steps))


def test_pins_are_played_on_one_torch_thread_and_the_threads_restored(small_dataset, traces):
    """Each step's forward is of a few rows: run_pins plays on one thread, then gives them back."""
    import torch

    envs = [make_line_env(small_dataset, traces, 1.0, mask=False) for _ in range(2)]
    during = set()

    def act(obs, masks):
        during.add(torch.get_num_threads())
        return np.zeros(len(obs), np.int64)  # wait: every attempt is accepted at its end

    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        _, played = run_pins(envs, [(e, []) for e in traces.ids[:3]], act)
        assert during == {1} and torch.get_num_threads() == 2
        assert played.attempts.tolist() == [1, 1, 1]
    finally:
        torch.set_num_threads(before)


@pytest.mark.parametrize(("inputs", "kernels"), [("ft", 0), ("ft+kin", 24)])
def test_streaming_actor_in_the_environment_equals_the_trace_path(small_dataset, inputs, kernels):
    """Online (one forward for all envs per step) and batch beliefs give the same costs."""
    from agents.batched import StreamingRuleActor
    from collar_gym.envs import CollarScrewLineEnv

    model = train_model(small_dataset, inputs, replace(FAST, kernels=kernels))
    traces = trace_arrays(list(small_dataset), model=model, temperature=0.7)
    fitted = fit_rules(traces, Formulation("pin"))
    seed = 2
    plan_ids = retry_plan(traces.ids, seed)
    pins = [(e, plan_ids[i]) for i, e in enumerate(traces.ids)]
    for name in ("threshold", "lsmc", "lsmc_jams", "full_length"):
        rule = fitted.rules[name]
        envs = [CollarScrewLineEnv(dataset=small_dataset, split="all", stride=STRIDE, window=32,
                                   channels=model.channels) for _ in range(5)]  # fmt: skip
        actor = StreamingRuleActor(
            model, 0.7, None, rule, envs[0].mean, envs[0].std, envs[0].period
        )
        decided, played = run_pins(envs, pins, actor)
        steps, verdicts = decide(rule, traces)
        trace_costs = fitted.formulation.pin_play(
            traces, verdicts, decision_times(traces, steps), retry_positions(traces, seed)
        ).costs
        assert [d[0]["verdict"] for d in decided] == verdicts.tolist(), name
        # a retry's decision is its episode's, at its own step
        for attempts in decided:
            for a in attempts:
                row = traces.ids.index(a["episode"])
                assert (a["verdict"], a["step"]) == (verdicts[row], steps[row]), name
        assert np.allclose(played.costs, trace_costs), name


@pytest.mark.parametrize(("inputs", "stride", "window"), [("ft+kin", STRIDE, 32), ("ft", 40, 64)])
def test_streaming_actor_beliefs_are_the_batch_paths_bit_for_bit(
    small_dataset, inputs, stride, window
):
    """At every step the batched actor's belief is the batch forward's on the samples its
    windows gave back, to the bit, whatever the number of environments beside it; with a
    stride past one block too (two blocks may complete in one step)."""
    from agents.batched import StreamingRuleActor
    from agents.common.stream import StreamSpec, StreamState
    from collar_gym.envs import CollarScrewLineEnv

    model = train_model(small_dataset, inputs, replace(FAST, hidden=TrainSettings().hidden))
    ids = small_dataset.ids[:9]

    def env():
        return CollarScrewLineEnv(dataset=small_dataset, split="all", stride=stride,
                                  window=window, channels=model.channels)  # fmt: skip

    # the samples a policy's windows give back: the observations are normalised float32,
    # so these are not always the recording's (the trace path's)
    probe, shown = env(), {}
    spec = StreamSpec.from_env(probe)
    for e in ids:
        obs, _ = probe.reset(options={"episode": e, "retries": []})
        state, ended = StreamState(), False
        while not ended:
            state.update(spec, obs["signals"], float(obs["elapsed"][0]))
            obs, _, _, _, info = probe.step(0)
            ended = info["attempt_ended"]
        shown[e] = state.stream()
    blocks, ends = model.beliefs([shown[e] for e in ids])
    expected = dict(zip(ids, zip(blocks, ends, strict=True), strict=True))

    class Logged(StreamingRuleActor):
        def __call__(self, envs, observations, masks, fresh, at_end):
            out = super().__call__(envs, observations, masks, fresh, at_end)
            for e, end in zip(envs.tolist(), at_end.tolist(), strict=True):
                episode = games[e].unwrapped.episode.id
                self.log.append((episode, int(self.seen[e]), end, self.proba[e].copy()))
            return out

    for n_envs in (1, 4):
        games = [env() for _ in range(n_envs)]
        actor = Logged(model, 1.0, None, AlwaysMounted(), probe.mean, probe.std, probe.period)
        actor.log = []
        run_pins(games, [(e, []) for e in ids], actor)
        assert {e for e, *_ in actor.log} == set(ids)
        for e, seen, end, proba in actor.log:
            block, verdict = expected[e]
            want = verdict if end else block[seen // BLOCK]
            assert np.array_equal(proba, want), (n_envs, e, seen, end)
    with pytest.raises(ValueError, match="stride must not exceed their window"):
        actor = StreamingRuleActor(model, 1.0, None, AlwaysMounted(), probe.mean, probe.std,
                                   probe.period / 4)  # a wrong period: 4x the samples  # fmt: skip
        run_pins([env()], [(ids[0], [])], actor)


def test_jam_visibility_counts_a_jam_from_the_step_its_belief_reaches_the_level():
    """Onset at 1.0 s, steps 0.5 s apart: jam 0 shows at 1.5 s, jam 1 never, and the mounted
    attempt's spike before its first contact is no alarm but its later one is."""
    from agents.scoring import jam_visibility
    from agents.trace_arrays import TraceArrays

    jam_prob = np.array([
        [0.1, 0.1, 0.2, 0.6, 0.3, 0.3],  # jam, shown at step 3 (1.5 s) and remembered after
        [0.1, 0.1, 0.2, 0.2, 0.2, 0.2],  # jam, never shown
        [0.9, 0.1, 0.1, 0.1, 0.1, 0.1],  # mounted, spike before contact only
        [0.1, 0.1, 0.1, 0.1, 0.7, 0.1],  # mounted, a false alarm after contact
    ])  # fmt: skip
    cal = np.stack([(1 - jam_prob) / 2, (1 - jam_prob) / 2, jam_prob], axis=-1)
    times = np.tile(np.arange(6) * 0.5, (4, 1))
    ready = times >= 0.5
    traces = TraceArrays(
        ["j0", "j1", "m0", "m1"], np.array([2, 2, 0, 0]), cal, cal, times, ready,
        np.full(4, 5), np.full(4, 2.5), np.array([1.0, 1.0, np.nan, np.nan]),
    )  # fmt: skip
    v = jam_visibility(traces, 0.5, after_s=(0.0, 0.5, 2.0))
    assert v["n_jams"] == v["n_onsets"] == 2
    assert v["shown_after_onset"] == {"0": 0.0, "0.5": 0.5, "2": 0.5}
    assert v["shown_by_end"] == 0.5 and v["mounted_shown"] == 0.5
    low = jam_visibility(traces, 0.15)  # both jams reach 0.2 at the onset's own step
    assert low["shown_after_onset"]["0"] == 1.0 and low["shown_by_end"] == 1.0
    # recorded data: no onset known, the jams still count by the end
    unknown = jam_visibility(replace(traces, onset=np.full(4, np.nan)), 0.5, after_s=(0.0,))
    assert (unknown["n_jams"], unknown["n_onsets"]) == (2, 0)
    assert unknown["shown_after_onset"] == {"0": None} and unknown["shown_by_end"] == 0.5


def test_lsmc_features_have_the_width_of_the_rules_coefficients():
    from agents.stopping import LeastSquaresStopping, lsmc_features
    from agents.stopping.lsmc import N_FEATURES
    from agents.stopping.rule import WAIT

    cal = np.full((2, 3), 1 / 3)
    t = np.array([1.0, 30.0])
    assert lsmc_features(cal, t).shape == (2, N_FEATURES)
    rule = LeastSquaresStopping()  # all-zero coefficients: stopping costs what waiting does
    out = rule.step(np.zeros(2, np.int64), cal, cal, t, np.array([True, False]), np.zeros(2, bool))
    assert out[0] != WAIT and out[1] == WAIT  # the first may stop, the second has no contact yet


def test_the_last_step_holds_the_end_heads_verdict_on_every_path(small_dataset):
    """Traces, the one-at-a-time policies and the calibration treat the last step alike."""
    import gymnasium as gym

    from agents.benchmark import calibrate_traces
    from agents.common import Belief
    from agents.evaluation import run_policy
    from agents.policies.baselines import FullLengthPolicy
    from agents.stopping import FullLength
    from agents.trace_arrays import concat_traces
    from classifiers.streaming import episode_streams

    model = train_model(small_dataset, "ft", FAST)
    episodes = list(small_dataset)
    blocks, ends = model.beliefs(episode_streams(episodes, model.channels))
    traces = trace_arrays(episodes, model=model, temperature=0.5)
    network = trace_arrays(episodes, blocks, temperature=0.5)  # no end head's verdicts
    assert network.end is None and np.array_equal(traces.end, ends)
    for i, last in enumerate(traces.last):
        assert (traces.raw[i, last:] == ends[i]).all() and (traces.cal[i, last:] == ends[i]).all()
        assert np.array_equal(traces.cal[i, :last], network.cal[i, :last])
    assert not np.allclose(traces.cal[np.arange(len(episodes)), traces.last],
                           network.cal[np.arange(len(episodes)), network.last])  # fmt: skip
    hotter = traces.recalibrate(2.0, None)
    assert np.array_equal(hotter.cal[np.arange(len(episodes)), traces.last], ends)
    # the calibration is the network's: the end head's verdicts take no part in its fit
    moved = replace(traces, end=np.roll(ends, 1, axis=0))
    moved = replace(moved, raw=moved.raw.copy())
    for i, last in enumerate(traces.last):
        moved.raw[i, last:] = moved.end[i]
    assert calibrate_traces(moved)[1] == calibrate_traces(traces)[1]
    assert calibrate_traces(network)[1] != calibrate_traces(traces)[1]
    with pytest.raises(ValueError, match="with and without the end head"):
        concat_traces([traces, network])
    # one episode at a time, the full-length verdict is the end head's, as along the traces
    env = gym.make("CollarScrew-v0", dataset=small_dataset, split="all", stride=STRIDE,
                   window=32, channels=model.channels)  # fmt: skip
    results = run_policy(env, FullLengthPolicy(Belief(model.scorer)))
    env.close()
    verdicts = decide(FullLength(), traces)[1]
    assert [r.verdict for r in results] == verdicts.tolist() == ends.argmax(axis=1).tolist()


def test_the_benchmarks_calibration_weighs_episodes_as_the_demos_does(traces):
    """Two paths fit the same calibration: each episode's steps after contact and before its
    end weigh 1 in all (episodes of the fixture differ in length, so weights matter)."""
    from agents.benchmark import calibrate_traces
    from agents.calibration import calibrate
    from agents.traces import BeliefTrace

    mask = traces.ready & traces.before_end()
    assert len(set(mask.sum(axis=1).tolist())) > 1
    episodes = [
        BeliefTrace(str(i), int(y), np.zeros(m.sum()), raw[m], 1.0)
        for i, (y, raw, m) in enumerate(zip(traces.labels, traces.raw, mask, strict=True))
        if m.any()
    ]
    fit = calibrate_traces(traces)[1]
    expected = calibrate(episodes)
    assert fit["temperature"] == pytest.approx(expected["temperature"], rel=1e-6)
    np.testing.assert_allclose(fit["bias"], expected["bias"], atol=1e-6)


def test_rules_wait_for_the_detected_contact_without_the_event():
    # recorded data has no first_contact event: readiness comes from the forces (free air
    # until sample 40 in these episodes)
    episode = contact_dataset()[0]
    blocks = [np.full((len(episode) // BLOCK + 1, 3), 1 / 3)]
    traces = trace_arrays([episode], blocks)
    newest = step_samples(len(episode)) - 1
    assert traces.ready[0, : len(newest)].tolist() == (newest >= 40).tolist()
    assert not traces.ready[0, 0] and traces.ready[0, len(newest) - 1]


def test_wrong_shapes_are_named_on_the_evaluation_path(small_dataset):
    from agents.batched import StreamingRuleActor
    from collar_gym.envs import CollarScrewLineEnv

    model = train_model(small_dataset, "ft+kin", replace(FAST, end_iterations=0))
    env = CollarScrewLineEnv(dataset=small_dataset, split="all", stride=STRIDE, window=32)
    with pytest.raises(ValueError, match=r"mean and std have shapes \(6,\) and \(6,\): the "
                                         r"model reads 8 channels.*channels=model.channels"):  # fmt: skip
        StreamingRuleActor(model, 1.0, None, AlwaysMounted(), env.mean, env.std, env.period)
    episodes = list(small_dataset)[:2]
    n = len(episodes[1]) // BLOCK + 1
    with pytest.raises(ValueError, match="2 episodes but 1 belief arrays"):
        trace_arrays(episodes, [np.full((n, 3), 1 / 3)])
    with pytest.raises(ValueError, match=rf"episode 'x0001' of {len(episodes[1])} samples: "
                                         rf"expected beliefs of shape \({n}, 3\)"):  # fmt: skip
        trace_arrays(episodes, [np.full((len(episodes[0]) // BLOCK + 1, 3), 1 / 3)] * 2)


def _synthetic_traces(
    labels: np.ndarray,
    steps: int,
    last: np.ndarray,
    ready_from: int,
    informed_from: int = 0,
    dt: float = 0.3,
):
    """Traces ready from step ``ready_from`` whose calibrated belief leans to the true class
    from step ``informed_from`` on (before it: noise)."""
    from agents.trace_arrays import TraceArrays

    n = len(labels)
    proba = np.random.default_rng(0).dirichlet(np.ones(3), (n, steps))
    lean = np.eye(3)[labels][:, None, :] * (np.arange(steps) >= informed_from)[None, :, None]
    proba = 0.2 * proba + 0.8 * np.where(lean.any(-1, keepdims=True), lean, 1 / 3)
    times = np.minimum(np.arange(steps)[None, :], last[:, None]) * dt
    ready = np.tile(np.arange(steps) >= ready_from, (n, 1))
    onset = np.where(labels == 2, 1.0, np.nan)
    return TraceArrays(
        [f"e{i}" for i in range(n)], labels, proba, proba.copy(), times, ready, last,
        last * dt, onset,
    )  # fmt: skip


def test_cost_aware_time_bins_before_any_fitting_contact_borrow_the_first_filled_one():
    """Fitting episodes touch at 6 s (time bin 3): an episode that touches sooner is judged
    by bin 3's costs over all groups, as an empty bin later on is, not by zeros that make
    "now" (0) at most "later" (0) and commit it at once."""
    from agents.stopping import fit_cost_aware

    labels = np.arange(120) % 3
    fitted = fit_cost_aware(
        _synthetic_traces(labels, 60, np.full(120, 59), 20, informed_from=40), Formulation()
    )
    for table in (fitted.now, fitted.later):
        assert (table[:3] == table[0, 0]).all() and table[0, 0] > 0
    assert fitted.now[0, 0] > fitted.later[0, 0]  # there, waiting for evidence pays
    steps, _ = decide(fitted, _synthetic_traces(labels, 60, np.full(120, 59), 1, 40))
    assert (steps[:, None] > np.arange(20)).all()  # the zeros committed them all at step 1


def test_cost_aware_measures_the_step_on_every_episode_and_needs_a_contact():
    """A one-step first episode has no spacing to measure: the step comes from all of them."""
    from agents.stopping import fit_cost_aware

    labels = np.arange(60) % 3
    last = np.full(60, 39)
    whole = fit_cost_aware(_synthetic_traces(labels, 40, last, 3), Formulation())
    last[0] = 0
    short = _synthetic_traces(labels, 40, last, 3)
    with np.errstate(all="raise"):
        fitted = fit_cost_aware(short, Formulation())
    assert np.isfinite(fitted.later).all()
    # the horizons are those of the regular spacing: as far as the end on every episode
    assert fitted.later.shape == whole.later.shape
    never = replace(short, ready=np.zeros_like(short.ready))
    with pytest.raises(ValueError, match="none of the 60 fitting episodes has a step after"):
        fit_cost_aware(never, Formulation())


def test_lsmc_waits_where_too_few_fitting_episodes_ran_on_to_fit_a_step():
    """Of 200 fitting episodes 5 run past step 29: the steps after it have too few to fit,
    the fit takes them to wait, and so does the rule (their zero coefficients made "stop"
    (0) at most "wait" (0) and committed every episode still running there at once)."""
    from agents.stopping import fit_lsmc
    from agents.stopping.rule import WAIT

    labels = np.arange(200) % 3
    last = np.where(np.arange(200) < 195, 29, 59)
    traces = _synthetic_traces(labels, 60, last, 1, informed_from=45)
    rule = fit_lsmc(traces, Formulation())
    assert 20 < rule.last_fitted < 29 and not rule.stop_coef[rule.last_fitted + 1 :].any()
    long = slice(195, 200)
    cal, ready = traces.cal[long], np.ones(5, bool)
    for k in (rule.last_fitted + 1, 40, 58):
        at = np.full(5, k)
        out = rule.step(at, cal[:, k], cal[:, k], traces.times[long, k], ready, np.zeros(5, bool))
        assert (out == WAIT).all(), k
    end = rule.step(np.full(5, 59), cal[:, 59], cal[:, 59], traces.times[long, 59], ready,
                    np.ones(5, bool))  # fmt: skip
    assert (end != WAIT).all()  # the recording's end still decides
