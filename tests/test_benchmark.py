"""The benchmark's protocol end to end on small data, and its parts: RL agents, aeon peers."""

from __future__ import annotations

import itertools
import json
import sys
from dataclasses import replace
from functools import partial
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from agents import peers, report_benchmark, rl_line
from agents.benchmark import (
    FRESH_SEED,
    PROFILES,
    PROTOCOL_VERSION,
    REPLICATED,
    BenchmarkConfig,
    run_benchmark,
)
from agents.cli import app
from agents.common.rl_config import RLConfig
from agents.evaluation import mean_ci
from agents.rl_line import (
    ADVICE_SIZE,
    HISTORY,
    OBS_SIZE,
    STOP_COST_UNIT,
    BeliefTrajectory,
    agent_decisions,
    expected_agent_cost,
    fit_advice,
    line_config,
    load_advice,
    make_line_env,
    train,
)
from agents.scoring import VISIBILITY_LEVELS
from agents.stopping import Formulation, LeastSquaresStopping
from agents.stopping.lsmc import N_FEATURES
from agents.trace_arrays import trace_arrays
from classifiers.streaming import TrainSettings, train_model
from collar_gym.data import CLASSES, PHASES, Dataset, write_dataset
from collar_gym.envs.actions import verdict_action
from tests.conftest import make_episode
from tests.support.forks import children_finish

OUTCOMES = ["mounted"] * 18 + ["not_mounted"] * 8 + ["jammed"] * 4


@pytest.fixture
def bench_data():
    data = Dataset([make_episode(f"x{i:04d}", o, length=300 + 100 * (i % 3), seed=i)
                    for i, o in enumerate(OUTCOMES)])  # fmt: skip
    fresh = Dataset([make_episode(f"y{i:04d}", o, length=300, seed=100 + i)
                     for i, o in enumerate(OUTCOMES[::3])])  # fmt: skip
    return data, fresh


def test_tiny_benchmark_writes_the_schema(tmp_path, bench_data):
    data, fresh = bench_data
    results = run_benchmark(tmp_path, data, "tiny", fresh=fresh, progress=lambda _: None)
    on_disk = json.loads((tmp_path / "results.json").read_text())
    numerics = on_disk["protocol"]["numerics"]  # what decides the run's last bits, recorded
    assert numerics["mkl_compatible"] == (numerics["mkl_mode"] == "COMPATIBLE")
    assert {"torch", "torch_cpu_capability", "cpu"} <= set(numerics)
    assert "- numerics: MKL in " in (tmp_path / "report.md").read_text()
    timings = ", ".join(f"{k} {v:.1f}" for k, v in on_disk["timings_s"].items())
    assert f"- timings (s): {timings}\n" in (tmp_path / "report.md").read_text()  # not a dict
    # a fresh set given by the caller is not the protocol's seeded one, and the report says so
    assert on_disk["protocol"]["fresh_seed"] is None
    assert on_disk["protocol"]["differs_from_profile"] == {}
    assert "- fresh simulated set: given by the caller" in (tmp_path / "report.md").read_text()
    assert "- settings: profile tiny's" in (tmp_path / "report.md").read_text()
    # the fixture's episodes are not simulated: the report says the fresh set is another domain
    assert on_disk["protocol"]["data_sources"] == ["real"]
    assert ("- data: the beliefs learn from the dataset's `real` episodes, not the simulator's "
            "alone; the fresh simulated set's rows measure how they carry over to the simulator. "
            "The test split is the dataset's own.") in (tmp_path / "report.md").read_text()  # fmt: skip
    for key in ("sets", "sets_single_attempt"):
        for name, n in (("test", 6), ("simulated", len(fresh))):
            block = on_disk[key][name]
            assert block["n_episodes"] == n
            for policy in ("full_length[ft]", "cost_aware[ft+kin]", "lsmc[ft]", "threshold[ft]",
                           "always_mounted", "abort_at_contact", "oracle", "oracle_at_end"):  # fmt: skip
                s = block["policies"][policy]
                for field in ("mean_cost", "cost_ci95", "paired_cost_difference", "mounted_precision",
                              "jammed_recall", "abort_rate", "earliness"):  # fmt: skip
                    assert field in s
                assert set(s["jam_onset_delay"]) >= {"median", "p90"}
            assert block["policies"]["full_length[ft]"]["paired_cost_difference"] == [0.0, 0.0, 0.0]
    # abort_at_contact never mounts a pin: at the pin level it pays the manual rework
    assert on_disk["sets"]["test"]["policies"]["abort_at_contact"]["mean_cost"] > 8.0
    assert on_disk["targets"]["beat_peers"]["met"] is None  # the tiny profile fits no peers
    for name in ("test", "simulated"):  # how soon each set's jams show in each belief
        visibility = on_disk["sets"][name]["jam_visibility"]
        assert set(visibility) == {"ft", "ft+kin"}
        assert [v["level"] for v in visibility["ft"]] == list(VISIBILITY_LEVELS)
    report = (tmp_path / "report.md").read_text()
    assert "## Targets" in report and "not run (this profile)" in report
    # the timing alone: the true outcome at the first contact and at the end, from their rows
    sim = on_disk["sets"]["simulated"]["policies"]
    assert on_disk["targets"]["best_early"]["true_outcome"] == {
        "at_contact": sim["oracle"]["mean_cost"],
        "at_end": sim["oracle_at_end"]["mean_cost"],
    }
    assert "(`oracle_at_end`, a perfect full_length)" in report
    # bench_eval's "every policy" counts the rows that read a belief (the aeon peers read their own)
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from bench_eval import belief_policies

    reading = [p for p in sim if "[" in p and not p.startswith("aeon_")]
    assert belief_policies(PROFILES["tiny"]) == len(reading) > 0
    assert belief_policies(BenchmarkConfig()) == 17  # 7 a belief on 2 inputs, 3 RL agents
    assert "Jam visibility" in report and "| ft+kin | 0.5 |" in report
    for png in ("cost_vs_earliness_test.png", "detection_cdf_simulated.png"):
        assert (tmp_path / png).stat().st_size > 1000
    assert results["protocol"]["version"] == PROTOCOL_VERSION == 6
    assert results["protocol"]["n_deciding"] == results["protocol"]["n_fitting"] == 24


def test_the_command_line_sizes_the_fresh_set(tmp_path, bench_data):
    """``--fresh-episodes`` simulates a fresh set of that size (into the suite's cache)."""
    write_dataset(bench_data[0], tmp_path / "data")
    command = ["benchmark", "--out", str(tmp_path / "out"), "--data", str(tmp_path / "data"),
               "--profile", "tiny", "--no-rl", "--fresh-episodes"]  # fmt: skip
    result = CliRunner().invoke(app, [*command, "4"])
    assert result.exit_code == 0, result.output
    results = json.loads((tmp_path / "out" / "results.json").read_text())
    assert results["sets"]["simulated"]["n_episodes"] == 4
    assert "the fresh simulated set, 4 episodes" in result.output
    assert results["protocol"]["fresh_seed"] == FRESH_SEED
    # a run off its profile's settings says in which, in results.json and at the report's top
    assert results["protocol"]["differs_from_profile"] == {"fresh_episodes": [4, 6]}
    report = (tmp_path / "out" / "report.md").read_text()
    assert "- settings: **1 differ from profile tiny's**: fresh_episodes 4 (tiny: 6)" in report
    refused = CliRunner().invoke(app, [*command, "0"])
    assert refused.exit_code == 2 and "--fresh-episodes" in refused.output
    again = CliRunner().invoke(app, [*command, "4", "--policy-episodes", "3"])
    assert again.exit_code == 0, again.output
    results = json.loads((tmp_path / "out" / "results.json").read_text())
    assert results["protocol"]["n_policy_episodes"] == 3
    assert (
        "also fitted on 3 simulated policy episodes" in (tmp_path / "out" / "report.md").read_text()
    )
    # policy episodes beside simulated fitting ones would go unused: refused before any work
    both = CliRunner().invoke(
        app, [*command, "4", "--policy-episodes", "3", "--train-episodes", "2"]
    )
    assert isinstance(both.exception, ValueError)  # `collar-screw` prints it as one line, exit 2
    assert "policy_episodes 3: applies only with train_episodes 0" in str(both.exception)
    assert json.loads((tmp_path / "out" / "results.json").read_text()) == results


def test_the_report_names_the_domain_only_when_the_data_is_not_simulated():
    protocol = {"data_sources": ["sim"], "n_policy_episodes": 1000, "config": {"train_episodes": 0}}
    assert report_benchmark._domain(protocol) == []
    mixed = report_benchmark._domain(protocol | {"data_sources": ["real", "sim"],
                                                 "config": {"train_episodes": 500}})  # fmt: skip
    assert mixed[0].startswith("- data: the beliefs learn from the dataset's `real`, `sim` "
                               "episodes (and 500 simulated ones), not the simulator's alone")  # fmt: skip
    assert "also fitted on 1000 simulated policy episodes (`--policy-episodes 0`" in mixed[0]


def test_policy_episodes_join_the_fitting_set_for_every_decision(tmp_path, bench_data):
    """The simulated policy episodes (real simulations, into the suite's temporary cache)
    are fitted on by the rules beside the fitting set; the belief learns from the split."""
    data, fresh = bench_data
    base = run_benchmark(tmp_path / "a", data, "tiny", fresh=fresh, progress=lambda _: None)
    more = run_benchmark(tmp_path / "b", data, "tiny", fresh=fresh, progress=lambda _: None,
                         overrides={"policy_episodes": 3})  # fmt: skip
    assert more["protocol"]["n_deciding"] == more["protocol"]["n_fitting"] + 3 == 27
    # the same belief on the test sets, rules fitted on other traces
    for name in ("full_length[ft]", "always_mounted", "oracle"):
        assert (more["sets"]["simulated"]["policies"][name]["mean_cost"]
                == base["sets"]["simulated"]["policies"][name]["mean_cost"])  # fmt: skip
    assert more["fitted"]["ft"]["pin"]["retry_value"] != base["fitted"]["ft"]["pin"]["retry_value"]


class _AbortFirstAcceptRetries:
    """An RL-like agent: aborts the pin's first attempt at contact, accepts every retry
    (its observation tells the attempts aborted so far), so the pins it plays differ from
    those its first attempts' verdicts give when each retry is decided as a first attempt."""

    def predict(self, obs, deterministic=True, action_masks=None):
        first = obs[:, 3 * HISTORY + 1 + len(PHASES)] == 0
        return np.where(first & action_masks[:, 2], 2, 0), None


def test_rl_rows_integrate_the_retries_as_the_agent_decides_them(tmp_path, bench_data, monkeypatch):
    """An agent that decides a retry otherwise than a first attempt: its row's cost is the
    mean, over every sequence of attempts of the set, of what the environment charges."""
    from agents.batched import run_pins

    data, fresh = bench_data
    calls = {}

    def decisions(agent, episodes, traces, fitting, config, advice):
        out = agent_decisions(agent, episodes, traces, fitting, config=config, advice=advice)
        calls[len(traces)] = (agent, episodes, traces, fitting, config, advice, out)
        return out

    four_actions = line_config(actions="verdict", observation="trajectory")
    monkeypatch.setattr(
        rl_line, "train_agents",
        lambda *a, **k: {"rl_ppo_s0": (_AbortFirstAcceptRetries(), four_actions, None)},
    )  # fmt: skip
    monkeypatch.setattr(rl_line, "agent_decisions", decisions)
    results = run_benchmark(tmp_path, data, "tiny", fresh=fresh, progress=lambda _: None,
                            overrides={"rl": True, "inputs": ("ft+kin",)})  # fmt: skip
    row = results["sets"]["test"]["policies"]["rl_ppo_s0[ft+kin]"]
    assert row["abort_rate"] > 0.5  # it aborted first attempts, which a rule would retry alike
    assert row["manual_rework_rate"] == 0.0  # but it accepts every retry
    assert row["mean_attempts"] == pytest.approx(1 + row["abort_rate"])
    agent, episodes, traces, fitting, config, advice, (steps, verdicts) = calls[6]
    assert (verdicts[0] != 0).mean() == row["abort_rate"] and (verdicts[1:] == 0).all()
    envs = [make_line_env(Dataset(list(fitting) + list(episodes)), traces, 1.0, True,
                          config.action_repeat, False, advice, config.jams_first)
            for _ in range(8)]  # fmt: skip
    every = [(traces.ids[i], [traces.ids[j] for j in rest])
             for i, *rest in itertools.product(range(len(traces)), repeat=3)]  # fmt: skip
    _, played = run_pins(envs, every, lambda obs, masks: agent.predict(obs, action_masks=masks)[0])
    assert row["mean_cost"] == pytest.approx(played.costs.mean(), rel=1e-9)
    assert row["mean_attempts"] == pytest.approx(played.attempts.mean(), rel=1e-9)
    reference = results["sets"]["test"]["policies"]["full_length[ft+kin]"]
    assert row["paired_cost_difference"][0] == pytest.approx(
        row["mean_cost"] - reference["mean_cost"]
    )


def test_agent_decisions_refuse_an_agent_that_is_not_deterministic(bench_data):
    data, fresh = bench_data
    model = train_model(data, "ft", TrainSettings(epochs=1, hidden=8))
    traces = trace_arrays(list(fresh), model=model)

    class Fickle:  # at contact, aborts or waits at random
        rng = np.random.default_rng(0)

        def predict(self, obs, deterministic=True, action_masks=None):
            coin = self.rng.uniform(size=len(obs)) < 0.5
            return np.where(action_masks[:, 2] & coin, 2, 0), None

    with pytest.raises(RuntimeError, match="does not decide deterministically"):
        agent_decisions(Fickle(), list(fresh), traces, list(data),
                        config=line_config(actions="verdict", observation="trajectory"))  # fmt: skip


def test_rl_agent_trains_saves_its_config_and_is_evaluated_in_batches(tmp_path, bench_data):
    data, fresh = bench_data
    model = train_model(data, "ft", TrainSettings(epochs=1, hidden=8))
    traces = trace_arrays(list(data), model=model)
    env = make_line_env(data, traces, 0.25, mask=False)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert not env.action_masks()[1:].any()  # before the first contact
    while not env.action_masks()[2]:
        env.step(0)
    assert env.action_masks().tolist() == [True, False, True, True]  # accept = wait to the end
    config = line_config(total_timesteps=64, n_envs=2, n_steps=32, batch_size=32)
    agent = train(config, data, traces, tmp_path / "ppo", progress=lambda _: None)
    assert RLConfig.load(tmp_path / "ppo") == config.resolved()
    assert (agent.n_steps, agent.batch_size, agent.n_epochs, agent.gamma) == (32, 32, 5, 1.0)
    assert (tmp_path / "ppo" / "learning_curve.png").exists()
    # the model kept is the one of the best validation cost, the last one beside it
    validation = json.loads((tmp_path / "ppo" / "validation.json").read_text())
    # the stratified 20 % of the 30 episodes
    assert validation["pins"] == 6 and validation["history"][-1]["step"] >= 64
    best = min(h["mean_cost"] for h in validation["history"])
    assert validation["best_mean_cost"] == best
    assert (tmp_path / "ppo" / "last_model.zip").exists()
    assert any((tmp_path / "ppo" / "tensorboard").iterdir())
    # the default observation reads the least-squares rule fitted on the fitting traces, the
    # validation pins left out, and saved with the run
    fit, held = data.train_test_split(config.seed, config.validation_fraction)
    assert validation["ids"] == [e.id for e in held]
    # the episodes it learned on: the fitting ones, the validation pins left out
    assert json.loads((tmp_path / "ppo" / "episodes.json").read_text())["ids"] == fit.ids
    held_traces = traces.subset([traces.ids.index(e.id) for e in held])
    advice = fit_advice(traces.subset([traces.ids.index(e.id) for e in fit]))
    saved = load_advice(tmp_path / "ppo")
    assert np.array_equal(saved.stop_coef, advice.stop_coef)
    assert np.array_equal(saved.wait_coef, advice.wait_coef)
    assert saved.formulation == advice.formulation
    with pytest.raises(FileExistsError, match="holds a run already"):
        train(config, data, traces, tmp_path / "ppo", progress=lambda _: None)
    # the kept model's validation cost is its expected pin cost on the held-out pins
    cost, first_aborts = expected_agent_cost(agent, list(held), held_traces, list(fit),
                                             config=config, advice=advice)  # fmt: skip
    assert cost == pytest.approx(validation["best_mean_cost"], rel=1e-12)
    kept = next(h for h in validation["history"] if h["mean_cost"] == best)
    assert first_aborts == kept["first_abort_rate"]
    fresh_traces = trace_arrays(list(fresh), model=model)
    with pytest.raises(ValueError, match="trained with"):
        agent_decisions(agent, list(fresh), fresh_traces, list(data), config=config)
    steps, verdicts = agent_decisions(agent, list(fresh), fresh_traces, list(data),
                                      config=config, advice=advice)  # fmt: skip
    assert steps.shape == verdicts.shape == (3, len(fresh)) and np.all(steps >= 0)
    assert isinstance(env, BeliefTrajectory)


def test_advice_ends_the_observation_with_the_least_squares_rules_costs(bench_data):
    data, _ = bench_data
    model = train_model(data, "ft", TrainSettings(epochs=1, hidden=8))
    traces = trace_arrays(list(data), model=model)
    rng = np.random.default_rng(0)  # any coefficients: the small set fits only zeros
    shape = (traces.cal.shape[1], N_FEATURES)
    advice = LeastSquaresStopping(
        Formulation("pin"), rng.normal(size=shape), rng.normal(size=shape)
    )
    plain = make_line_env(data, traces, 1.0, mask=False)
    advised = make_line_env(data, traces, 1.0, mask=False, advice=advice)
    assert advised.observation_space.shape == (OBS_SIZE + ADVICE_SIZE,)
    obs_plain, _ = plain.reset(seed=2)
    obs, _ = advised.reset(seed=2)
    seen_contact = False
    while True:
        assert np.array_equal(obs[:OBS_SIZE], obs_plain)  # the trajectory itself unchanged
        row, k = advised._row, min(advised._k, traces.last[advised._row])
        if traces.ready[row, k]:
            stop, wait = advice.regressed(np.array([k]), traces.cal[row, k][None],
                                          traces.times[row, k][None])  # fmt: skip
            expected = np.array([stop[0] - wait[0], stop[0] / STOP_COST_UNIT], np.float32)
            assert np.array_equal(obs[OBS_SIZE:], expected) and np.any(expected != 0)
            seen_contact = True
        else:
            assert not obs[OBS_SIZE:].any()  # nothing to advise before the first contact
        obs_plain, _, done, _, info = plain.step(0)
        obs, _, done_advised, _, _ = advised.step(0)
        assert done == done_advised
        if done or info["attempt_ended"]:
            break
    assert seen_contact


@pytest.mark.skipif(not peers.available(), reason="aeon is not installed (collar-gym[peers])")
def test_aeon_peers_decide_on_every_episode(bench_data):
    data, fresh = bench_data
    channels = ("fx", "fy", "fz")
    for name in peers.PEERS:
        clf, length = peers.fit_peer(name, list(data), channels)
        rule = peers.peer_rule(name, clf, length, list(fresh), channels)
        assert (rule.steps > 0).all() and (rule.steps <= length).all()
        assert set(rule.verdicts.tolist()) <= {0, 1, 2}


def test_targets_count_the_rl_agents_as_early_policies():
    def row(cost: float, ref: str = "full_length[ft]") -> dict:
        return {"mean_cost": cost, "paired_to": ref, "jam_onset_delay": {"median": 1.0},
                "paired_cost_difference": [cost - 3.0, cost - 3.5, cost - 2.5],
                "mounted_precision": 0.9, "jammed_recall": 0.5, "abort_rate": 0.3}  # fmt: skip

    policies = {"full_length[ft]": row(3.0), "lsmc[ft]": row(2.8), "rl_ppo_s0[ft]": row(2.0),
                "abort_at_contact": row(11.0), "always_mounted": row(3.5),
                "aeon_teaser[ft]": row(2.5)}  # fmt: skip
    results = {"sets": {"simulated": {"policies": policies, "n_episodes": 100},
                        "test": {"policies": policies, "n_episodes": 10}},
               "failure_rate": {"simulated": 0.3}, "peers_status": "included"}  # fmt: skip
    out = report_benchmark.targets(results)
    assert out["best_early"]["policy"] == "rl_ppo_s0[ft]"
    assert out["best_early"]["pins_for_paired_ci"] == 25  # 100 x (0.5 / 1.0)^2
    assert out["beat_peers"]["early_not_below_every_peer"] == ["lsmc[ft]"]
    assert out["rl"]["agents"]["rl_ppo_s0[ft]"]["met"]
    lines = report_benchmark.tried(results)
    assert "| rl_ppo_s0[ft] | 0.67 | +0.000 | 0.50 | 1.0 |" in lines  # 2.0 / 3.0, sorted first
    assert lines[4].startswith("| rl_ppo_s0[ft] |") and lines[5].startswith("| lsmc[ft] | 0.93 |")
    assert "cost ratio yes (closest: rl_ppo_s0[ft])" in lines[-2]
    assert "jammed recall no (closest: lsmc[ft])" in lines[-2]


def test_belief_seeds_judge_the_rules_alone_on_every_belief():
    def row(cost: float, high: float, ref: str = "full_length[ft]") -> dict:
        return {"mean_cost": cost, "paired_to": ref, "jam_onset_delay": {"median": 1.0},
                "paired_cost_difference": [cost - 3.0, cost - 3.5, high],
                "mounted_precision": 0.9, "jammed_recall": 0.96, "abort_rate": 0.3}  # fmt: skip

    protocol = {"full_length[ft]": row(3.0, 0.5), "lsmc[ft]": row(2.8, 0.1),
                "rl_ppo_s0[ft]": row(2.0, -0.5), "always_mounted": row(3.5, 1.0),
                "abort_at_contact": row(11.0, 8.0)}  # fmt: skip
    replica = {"full_length[ft]": row(3.0, 0.5), "lsmc[ft]": row(2.9, 0.2),
               "cost_aware_jams[ft]": row(2.7, -0.1)}  # fmt: skip
    results = {"sets": {name: {"policies": protocol, "n_episodes": 100} for name in ("simulated", "test")},
               "belief_seeds": {"s1": {name: {"policies": replica, "n_episodes": 100}
                                       for name in ("simulated", "test")}},
               "failure_rate": {"simulated": 0.3}, "peers_status": "included"}  # fmt: skip
    out = report_benchmark.targets(results)
    assert out["best_early"]["policy"] == "rl_ppo_s0[ft]"  # the headline counts the agents
    seeds = out["belief_seeds"]
    assert seeds["n_beliefs"] == 2
    # on the protocol's belief the rules alone: lsmc, whose interval reaches above 0
    assert seeds["beliefs"]["protocol"]["best_early"]["policy"] == "lsmc[ft]"
    assert seeds["beliefs"]["s1"]["best_early"]["policy"] == "cost_aware_jams[ft]"
    assert seeds["met_on"]["paired_ci_below_0"] == 1
    assert seeds["met_on"]["jammed_recall_at_least_0.95"] == 2
    assert seeds["met_on"]["test_split"] == 2
    lines = report_benchmark.seeds_section(seeds)
    assert "| s1 | cost_aware_jams[ft] | 2.700 / 3.000 | -0.300 [-0.800, -0.100] |" in lines[7]
    assert "paired_ci_below_0 1 of 2" in lines[-2]


def test_belief_seeds_replay_the_protocol_with_another_belief(tmp_path, bench_data):
    """Each seed's rows are those of a run whose belief models have that seed (forked children
    for two seeds), and seeds that repeat or equal the models' own are refused."""
    data, fresh = bench_data
    run = partial(run_benchmark, data=data, profile="tiny", fresh=fresh, progress=lambda _: None)
    both = run(tmp_path / "a", overrides={"belief_seeds": (1, 2)})
    models = {k: replace(v, seed=2) for k, v in PROFILES["tiny"].models.items()}
    alone = run(tmp_path / "b", overrides={"belief_seeds": (), "models": models})
    for name in ("test", "simulated"):
        replayed = both["belief_seeds"]["s2"][name]["policies"]
        assert set(replayed) == {f"{r}[{i}]" for r in REPLICATED for i in ("ft", "ft+kin")}
        for row, s in replayed.items():
            own = alone["sets"][name]["policies"][row]
            for key in ("mean_cost", "paired_cost_difference", "jammed_recall", "jam_onset_delay"):
                assert s[key] == own[key], (name, row, key)
    assert both["belief_seeds"]["s1"] != both["belief_seeds"]["s2"]
    assert "belief_seeds" not in alone  # none replayed
    assert (
        "## The targets over the belief's torch seeds" in (tmp_path / "a" / "report.md").read_text()
    )
    assert both["targets"]["belief_seeds"]["n_beliefs"] == 3
    for seeds in ((0,), (1, 1)):
        with pytest.raises(
            ValueError, match=r"belief_seeds .*: expected distinct seeds other than"
        ):
            run(tmp_path / "c", overrides={"belief_seeds": seeds})


def test_pins_for_interval_is_where_the_paired_interval_starts_to_exclude_0():
    rng = np.random.default_rng(0)
    d = rng.normal(-0.03, 1.0, 400)  # a paired difference whose interval holds 0 on 400 pins
    mean, low, high = mean_ci(d)
    assert low < 0 < high
    need = report_benchmark.pins_for_interval([mean, low, high], len(d))
    assert need > len(d)
    k = -(-need // len(d))  # the same pins k times over: the same mean and spread on k x 400
    assert k == 3 and mean_ci(np.tile(d, k))[2] < 0
    assert mean_ci(np.tile(d, k - 1))[2] > 0  # fewer than it said: the interval still holds 0
    assert report_benchmark.pins_for_interval([0.0, -0.1, 0.1], 400) is None


def test_action_repeat_waits_several_steps_and_reports_the_decision_step(bench_data):
    data, _ = bench_data
    model = train_model(data, "ft", TrainSettings(epochs=1, hidden=8))
    traces = trace_arrays(list(data), model=model)
    one = make_line_env(data, traces, 1.0, mask=False)
    four = make_line_env(data, traces, 1.0, mask=False, repeat=4)
    obs1, _ = one.reset(seed=3)
    obs4, _ = four.reset(seed=3)
    total, steps = 0.0, 0
    for _ in range(4):  # four single waits are one repeated wait
        obs1, reward, *_ = one.step(0)
        total, steps = total + reward, steps + 1
    obs4, reward4, _, _, info4 = four.step(0)
    assert np.array_equal(obs1, obs4) and reward4 == pytest.approx(total)
    assert info4["belief_step"] == 3  # the last of the four steps it covered
    while not four.action_masks()[2]:
        four.step(0)
    k = four._k
    _, _, _, _, info = four.step(3)  # a verdict is never repeated
    assert info["attempt_ended"] and info["belief_step"] == k


def test_halt_actions_abort_with_the_cheaper_procedure_under_the_belief(bench_data):
    data, _ = bench_data
    model = train_model(data, "ft", TrainSettings(epochs=1, hidden=8))
    traces = trace_arrays(list(data), model=model)
    env = make_line_env(data, traces, 1.0, mask=False, halt=True)
    assert env.action_space.n == 2
    env.reset(seed=1)
    assert env.action_masks().tolist() == [True, False]  # no abort before the first contact
    while not env.action_masks()[1]:
        env.step(0)
    belief = traces.cal[env._row, env._k]
    costs = env.unwrapped.line_costs.abort_cost()
    cheaper = 1 if belief @ costs[:, 1] <= belief @ costs[:, 2] else 2  # class index
    _, _, _, _, info = env.step(1)
    assert info["attempt_ended"] and info["verdict"] == CLASSES[cheaper]


def test_jams_first_allows_early_aborts_only_as_jammed(bench_data):
    data, _ = bench_data
    model = train_model(data, "ft", TrainSettings(epochs=1, hidden=8))
    traces = trace_arrays(list(data), model=model)
    traces.cal[::2] = [0.05, 0.9, 0.05]  # half the episodes: "not mounted" the cheaper abort
    jam = verdict_action(2)
    for halt in (True, False):
        env = make_line_env(data, traces, 1.0, mask=False, halt=halt, jams_first=True)
        free = make_line_env(data, traces, 1.0, mask=False, halt=halt)
        seen = set()
        for seed in range(len(data)):
            env.reset(seed=seed)
            free.reset(seed=seed)
            while True:
                masks, unmasked = env.action_masks(), free.action_masks()
                if env.unwrapped.at_end:
                    assert masks.tolist() == unmasked.tolist()  # the end: every abort
                    break
                if halt:
                    expected = unmasked[1] and env.abort_verdict() == jam
                    assert masks.tolist() == [True, expected]
                    seen.add(bool(expected) if unmasked[1] else None)
                else:
                    assert not masks[2] and masks[3] == unmasked[3]
                env.step(0)
                free.step(0)
        if halt:
            assert {True, False} <= seen  # both sides of the belief's abort procedure seen
    long_wait = make_line_env(data, traces, 1.0, mask=False, repeat=10_000, jams_first=True)
    long_wait.reset(seed=0)
    _, _, _, _, info = long_wait.step(0)  # a wait stops at the last step: the end's decision
    assert not info["attempt_ended"] and long_wait.unwrapped.at_end
    assert long_wait.action_masks()[2]  # where "not mounted" may abort
    with pytest.raises(ValueError, match="jams_first: CollarScrew-v0"):
        RLConfig(jams_first=True)


def test_validation_needs_a_held_out_pin(tmp_path, bench_data):
    data, _ = bench_data
    jam = next(e for e in data if e.label == 2)
    small = Dataset([*[e for e in data if e.label == 0][:2], jam])  # one jam: no stratified cut
    model = train_model(data, "ft", TrainSettings(epochs=1, hidden=8))
    traces = trace_arrays(list(small), model=model)
    with pytest.raises(ValueError, match="holds no pin out"):
        train(line_config(total_timesteps=64, n_envs=1, n_steps=32, batch_size=32), small, traces,
              tmp_path / "ppo", progress=lambda _: None)  # fmt: skip


def test_the_new_users_ppo_is_trained_scored_and_its_target_computed(tmp_path, bench_data):
    data, fresh = bench_data
    results = run_benchmark(tmp_path, data, "tiny", fresh=fresh, progress=lambda _: None,
                            overrides={"new_user": True, "inputs": ("ft",)})  # fmt: skip
    r = results["new_user_ppo"]["s0"]
    assert (tmp_path / "new_user_ppo" / "s0" / "model.zip").is_file()
    n_test = results["sets"]["test"]["n_episodes"]
    assert r["n_pins"] == n_test == sum(r["first_verdicts"].values())
    assert set(r["first_verdicts"]) == set(CLASSES)
    by_outcome = r["first_verdicts_by_outcome"]
    assert sum(sum(v.values()) for v in by_outcome.values()) == n_test
    given = [c for c, n in r["first_verdicts"].items() if n]
    assert r["one_verdict"] == (given[0] if len(given) == 1 else None)
    assert r["pays"] == (r["mean_cost"] < r["always_mounted_cost"])
    # accepting every attempt runs each test pin's one attempt to its end: the pin level's
    # always_mounted row on the same pins
    assert r["always_mounted_cost"] == pytest.approx(
        results["sets"]["test"]["policies"]["always_mounted"]["mean_cost"]
    )
    target = results["targets"]["new_user_ppo"]
    checks = target["seeds"]["s0"]["checks"]
    assert checks == {"not_one_verdict": r["one_verdict"] is None,
                      "below_always_mounted": r["pays"]}  # fmt: skip
    assert target["met"] == all(checks.values())
    report = (tmp_path / "report.md").read_text()
    assert "- a new user's PPO (SB3's defaults" in report
    assert ("met." if target["met"] else "MISSED.") in report


def test_the_demo_profile_trains_one_ppo_agent_and_no_dqn(tmp_path, bench_data, monkeypatch):
    from agents.benchmark import PROFILES

    data, _ = bench_data
    traces = trace_arrays(
        list(data), model=train_model(data, "ft", TrainSettings(epochs=1, hidden=8))
    )
    trained = []  # in this process (processes=1), so that the list sees every run
    monkeypatch.setattr(rl_line, "train", lambda run, *a, **k: trained.append(run))
    monkeypatch.setattr(rl_line, "load", lambda folder: (folder, None))
    monkeypatch.setattr(rl_line, "load_advice", lambda folder: None)
    demo = PROFILES["demo"]
    agents = rl_line.train_agents(traces, list(data), demo, tmp_path, progress=lambda _: None,
                                  processes=1)  # fmt: skip
    assert list(agents) == ["rl_ppo_s0"] and [r.algo for r in trained] == ["maskable_ppo"]
    assert (demo.inputs, demo.peers, demo.new_user, demo.policy_episodes) == (
        ("ft+kin",),
        False,
        False,
        0,
    )
    full = rl_line.train_agents(
        traces, list(data), PROFILES["full"], tmp_path, progress=lambda _: None, processes=1
    )
    assert list(full) == ["rl_ppo_s0", "rl_ppo_s1", "rl_dqn_s0"]


def test_agents_trained_side_by_side_are_those_trained_one_after_the_other(tmp_path, bench_data):
    data, _ = bench_data
    traces = trace_arrays(
        list(data), model=train_model(data, "ft", TrainSettings(epochs=1, hidden=8))
    )
    config = replace(BenchmarkConfig(), rl_timesteps=64, rl_seeds=(0, 1), dqn=True)
    lines: list[str] = []
    apart = rl_line.train_agents(traces, list(data), config, tmp_path / "apart",
                                 progress=lines.append, processes=1)  # fmt: skip
    together = rl_line.train_agents(traces, list(data), config, tmp_path / "together",
                                    progress=lambda _: None, processes=3)  # fmt: skip
    assert list(apart) == list(together) == ["rl_ppo_s0", "rl_ppo_s1", "rl_dqn_s0"]
    for name, (agent, run, advice) in apart.items():
        other, other_run, other_advice = together[name]
        assert run == other_run and np.array_equal(advice.stop_coef, other_advice.stop_coef)
        for a, b in zip(agent.policy.parameters(), other.policy.parameters(), strict=True):
            assert torch.equal(a, b), name
    assert any(line.startswith("  [ppo_s1] RL: maskable_ppo seed 1") for line in lines)


def test_a_training_that_fails_in_its_child_is_named(tmp_path):
    from agents.common.forks import side_by_side

    def fails() -> None:
        raise ValueError("no")

    done = tmp_path / "done"
    with pytest.raises(RuntimeError, match=r"failing \(exit code 1\)"):
        side_by_side({"failing": fails, "fine": done.touch}, processes=2)
    assert done.exists()  # the other job ran to its end


def test_a_child_does_not_wait_for_the_parents_openmp_threads(tmp_path):
    # the parent's OpenMP threads do not survive the fork; at the parent's width, MKL's QR (as
    # in SB3's orthogonal initialisation) would wait for them for ever
    setup = "import torch\ntorch.set_num_threads(2)\ntorch.linalg.qr(torch.randn(600, 600))"
    work = "torch.linalg.qr(torch.randn(600, 600))"
    assert children_finish(setup, work, tmp_path) == ["done0", "done1"]


def test_a_child_fits_gradient_boosting_after_the_parent_did(tmp_path):
    # scikit-learn imported before torch reads OpenMP's width from its own copy of OpenMP,
    # which torch's one thread does not reach: the end head's binning waited for ever
    setup = (
        "import sklearn.ensemble\nimport numpy as np\n"
        "x = np.random.default_rng(0).normal(size=(2000, 20)); y = (x[:, 0] > 0).astype(int)\n"
        "fit = lambda: sklearn.ensemble.HistGradientBoostingClassifier(max_iter=5).fit(x, y)\n"
        "fit()"
    )
    assert children_finish(setup, "fit()", tmp_path) == ["done0", "done1"]


def test_a_pins_last_observation_shows_where_it_ended(bench_data):
    data, _ = bench_data
    traces = trace_arrays(
        list(data), model=train_model(data, "ft", TrainSettings(epochs=1, hidden=8))
    )
    steps = np.arange(traces.cal.shape[1], dtype=np.float64)[None, :, None]  # each step its own
    traces = replace(traces, cal=np.broadcast_to(steps / 1e4, traces.cal.shape).copy())
    env = make_line_env(data, traces, 1.0, mask=False, repeat=1)
    obs, info = env.reset(seed=1)
    terminated = False
    while not terminated:  # wait: every attempt is accepted at its end, the pin's only one
        obs, _, terminated, _, info = env.step(0)
    row = traces.ids.index(info["episode_id"])
    k = min(info["belief_step"] + 1, int(traces.last[row]))
    newest = obs[3 * (HISTORY - 1) : 3 * HISTORY]
    assert np.allclose(newest, traces.cal[row, k]) and k > 0


def test_an_action_outside_the_space_is_refused(bench_data):
    data, _ = bench_data
    traces = trace_arrays(
        list(data), model=train_model(data, "ft", TrainSettings(epochs=1, hidden=8))
    )
    env = make_line_env(data, traces, 1.0, mask=False, halt=True)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action 3 is not in the action space Discrete\(2\)"):
        env.step(3)  # aborted before: any non-zero value did
    env.step(np.int64(0))
