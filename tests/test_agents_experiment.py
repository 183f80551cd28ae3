"""The evaluation pipeline end to end on a tiny real classifier: files, keys, no peeking."""

from __future__ import annotations

import contextlib
import hashlib
import inspect
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

import agents.experiment
import agents.validation
from agents import demo, rl
from agents.common import Belief
from agents.common.rl_config import EPISODES_FILE, trained_ids
from agents.experiment import evaluate, scorer_factory
from agents.policies import WaitingCost
from agents.report import _conclusion_text, conclusion, write_report
from agents.traces import record_traces
from agents.validation import STRIDE, WINDOW, calibrated_belief, make_eval_env, split_validation
from classifiers.artifacts import Artifact, train_artifact
from classifiers.estimator import TimeSeriesClassifier
from collar_gym.costs import DEFAULT_COSTS, TaskCosts
from collar_gym.data import SAMPLE_PERIOD, Dataset
from collar_gym.envs.collar_screw import CollarScrewEnv
from collar_gym.preprocessing import Pipeline
from tests.conftest import make_episode
from tests.support.agents import LevelScorer, level_dataset


class FitSpy:
    """Records, by entry point, the ids of every episode that reaches a fit.

    The entry points: the pre-processing's fit (the classifier's training episodes), the
    calibration and the waiting cost (the traces they are fitted on), and every episode
    the environment replays while policies are fitted or the RL agent is trained.
    """

    def __init__(self, mp: pytest.MonkeyPatch) -> None:
        self.seen: dict[str, set[str]] = {}
        self.fitting = False
        spy = self

        def record(entry: str, ids) -> None:
            spy.seen.setdefault(entry, set()).update(ids)

        def wrap(owner, name: str, entry: str, ids_of) -> None:
            real = getattr(owner, name)

            def spied(*args, **kwargs):
                record(entry, ids_of(*args, **kwargs))
                return real(*args, **kwargs)

            mp.setattr(owner, name, spied)

        wrap(Pipeline, "fit", "classifier", lambda self, dataset, *a, **k: dataset.ids)
        wrap(Pipeline, "fit_select", "classifier", lambda self, dataset: dataset.ids)
        wrap(agents.validation, "calibrate", "calibration", lambda traces: _trace_ids(traces))
        fit_waiting = WaitingCost.from_traces.__func__
        mp.setattr(
            WaitingCost,
            "from_traces",
            classmethod(
                lambda cls, traces, *a, **k: (
                    record("waiting cost", _trace_ids(traces)),
                    fit_waiting(cls, traces, *a, **k),
                )[1]
            ),
        )
        reset = CollarScrewEnv.reset

        def spied_reset(env, *args, **kwargs):
            obs, info = reset(env, *args, **kwargs)
            if spy.fitting:
                record("environment", [info["episode_id"]])
            return obs, info

        mp.setattr(CollarScrewEnv, "reset", spied_reset)
        fit_policies = agents.experiment.fit_policies

        def spied_fit_policies(*args, **kwargs):
            with self.phase():
                return fit_policies(*args, **kwargs)

        mp.setattr(agents.experiment, "fit_policies", spied_fit_policies)

    @contextlib.contextmanager
    def phase(self):
        """Count the environment's episodes as fitted on within this block."""
        self.fitting = True
        try:
            yield
        finally:
            self.fitting = False

    @property
    def ids(self) -> set[str]:
        return set().union(*self.seen.values())


def _trace_ids(traces) -> list[str]:
    return [t.episode_id for t in traces]


def assert_no_peeking(spy: FitSpy, test_ids) -> None:
    leaked = spy.ids & set(test_ids)
    assert not leaked, f"test episodes reached a fit: {sorted(leaked)}"


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    torch.set_num_threads(1)
    dataset = level_dataset(per_class=12)
    train, _ = dataset.train_test_split()
    fit, validation = split_validation(train)
    clf = TimeSeriesClassifier(
        model="mlp",
        params={"n_layers": 1, "n_units": 16},
        epochs=3,
        prefix_augmentation=0.5,
        seed=0,
        device="cpu",
    )
    with pytest.MonkeyPatch.context() as mp:
        spy = FitSpy(mp)
        artifact = train_artifact(fit, clf, Pipeline(length=200, segments=20, clean=False))
        out = tmp_path_factory.mktemp("rl")
        env = make_eval_env(dataset, "train")
        belief, _, _ = calibrated_belief(
            scorer_factory(artifact), env, validation, progress=lambda _: None
        )
        env.close()
        config = rl.RLConfig(
            total_timesteps=128, n_envs=2, stride=STRIDE, window=WINDOW, checkpoint_freq=64
        )
        with spy.phase():
            rl.train(
                dataset, config, out, belief=belief, episodes=validation.ids, progress_bar=False
            )
        results_dir = tmp_path_factory.mktemp("eval")
        results = evaluate(
            artifact, dataset, results_dir, out, simulated=validation, progress=lambda _: None
        )
    return dataset, artifact, out, validation, fit, results, results_dir, spy


def test_test_episodes_never_reach_a_fit(trained):
    dataset, _, _, validation, fit, _, _, spy = trained
    assert_no_peeking(spy, dataset.split("test").ids)
    # and the fits did see their own episodes: the classifier its part, the rest validation
    assert spy.seen["classifier"] == set(fit.ids)
    for entry in ("calibration", "waiting cost", "environment"):
        assert spy.seen[entry] == set(validation.ids), entry


@pytest.mark.parametrize("entry", ["classifier", "calibration"])
def test_the_no_peeking_check_catches_an_injected_test_episode(trained, entry):
    dataset, _, _, validation, fit, _, _, _ = trained
    intruder = dataset.split("test").ids[0]
    with pytest.MonkeyPatch.context() as mp:
        spy = FitSpy(mp)
        if entry == "classifier":
            leaky = Dataset([*fit, dataset.by_id(intruder)])
            clf = TimeSeriesClassifier("mlp", params={"n_units": 8}, epochs=1, device="cpu")
            train_artifact(leaky, clf, Pipeline(length=200, segments=20, clean=False))
        else:
            env = make_eval_env(dataset, "all")
            traces = record_traces(env, Belief(LevelScorer), [*validation.ids[:3], intruder])
            agents.validation.calibrate(traces)
    assert intruder in spy.seen[entry]
    with pytest.raises(AssertionError, match=intruder):
        assert_no_peeking(spy, dataset.split("test").ids)


def _files(folder: Path) -> dict[str, tuple[str, int]]:
    return {
        str(f.relative_to(folder)): (
            hashlib.sha256(f.read_bytes()).hexdigest(),
            f.stat().st_mtime_ns,
        )
        for f in sorted(folder.rglob("*"))
        if f.is_file()
    }


def test_a_belief_refuses_an_environment_of_another_channel_order(trained):
    # the scorer read the window's columns in its own order: reordered channels gave wrong
    # beliefs, silently
    import gymnasium as gym

    from agents.policies import ThresholdPolicy
    from agents.rl import BeliefObservation

    dataset, artifact, *_ = trained
    belief = Belief(scorer_factory(artifact))
    order = ["mx", "my", "mz", "fx", "fy", "fz"]
    reordered = gym.make("CollarScrew-v0", dataset=dataset, split="test", stride=STRIDE,
                         window=WINDOW, channels=order)  # fmt: skip
    message = r"reads the channels \['fx', .*\] in that order; the environment observes \['mx'"
    with pytest.raises(ValueError, match=message):
        ThresholdPolicy(belief, 0.5, 1, env=reordered)
    with pytest.raises(ValueError, match=message):
        BeliefObservation(reordered, belief)
    ThresholdPolicy(belief, 0.5, 1, env=make_eval_env(dataset, "test"))  # the default order
    same = Belief(scorer_factory(artifact, order))
    ThresholdPolicy(same, 0.5, 1, env=reordered)  # a scorer built for it


def test_a_belief_agent_is_played_only_on_the_classifier_it_learned_on(trained, tmp_path):
    dataset, artifact, rl_dir, *_ = trained
    rl.record_classifier(rl_dir, artifact, "classifier", Belief(scorer_factory(artifact)))
    assert rl.check_classifier(rl_dir / "model.zip", artifact)  # its own: accepted
    other, _ = _another_artifact(dataset)
    assert other.fingerprint() != artifact.fingerprint()
    with pytest.raises(ValueError, match="learned on the belief of another classifier"):
        rl.check_classifier(rl_dir, other)
    with pytest.raises(ValueError, match="learned on the belief of another classifier"):
        evaluate(other, dataset, tmp_path / "eval", rl_dir, progress=lambda _: None)
    saved = other.save(tmp_path / "same")
    assert Artifact.load(saved).fingerprint() == other.fingerprint()  # saving keeps it


def _another_artifact(dataset):
    train, _ = dataset.train_test_split()
    fit, _ = split_validation(train)
    clf = TimeSeriesClassifier("mlp", params={"n_units": 8}, epochs=1, seed=1, device="cpu")
    return train_artifact(fit, clf, Pipeline(length=200, segments=20, clean=False)), fit


def test_evaluate_writes_results_figures_and_report(trained):
    dataset, *_, results, tmp_path, _ = trained
    saved = json.loads((tmp_path / "results.json").read_text())
    names = {
        "threshold",
        "cost_aware",
        "full_length",
        "full_length_bayes",
        "always_mounted",
        "oracle",
        "rl",
    }
    assert set(saved["policies"]) == names and set(saved["sets"]) == {"test", "simulated"}
    for s in saved["policies"].values():
        for key in (
            "mean_cost",
            "mounted_precision",
            "jammed_recall",
            "earliness",
            "abort_rate",
            "detection_time",
        ):
            assert key in s
    # the same test episodes for every policy
    episodes = saved["episodes"]["test"]
    ids = [[r["episode_id"] for r in rs] for rs in episodes.values()]
    assert all(i == ids[0] for i in ids) and set(ids[0]) == set(dataset.split("test").ids)
    # the choices made on validation (that no test episode reached them: the tests above)
    assert {"threshold", "k", "search", "validation_scores"} <= set(saved["choices"])
    scores = saved["choices"]["validation_scores"]
    assert set(scores) == {"cost_aware", "full_length"}
    for s in scores.values():
        assert s["mean_cost"] >= 0 and 0 <= s["mounted_precision"] <= 1
    assert saved["policies"]["oracle"]["mean_cost"] <= min(
        s["mean_cost"] for s in saved["policies"].values()
    )
    for name in ("cost_vs_earliness_test.png", "detection_times_test.png", "report.md"):
        assert (tmp_path / name).stat().st_size > 0
    assert "Conclusion" in (tmp_path / "report.md").read_text()
    assert "`collar-screw benchmark` also prices each pin" in (tmp_path / "report.md").read_text()
    assert "Each 95 % CI is Student's t interval" in (tmp_path / "report.md").read_text()
    assert isinstance(results["conclusion"]["test"]["achieved"], bool)
    assert saved == json.loads(json.dumps(results, default=float))


def test_the_conclusion_names_a_policy_that_gives_every_episode_one_verdict():
    def summary(cost):
        return {"mean_cost": cost, "mounted_precision": 0.7, "jammed_recall": 0.0,
                "earliness_jammed": None}  # fmt: skip

    def played(verdicts):
        return [{"verdict": v, "cost": 1.0 + v} for v in verdicts]

    summaries = {p: summary(c) for p, c in (("full_length", 2.0), ("rl", 2.9), ("cost_aware", 1.4))}
    episodes = {"full_length": played([0, 1, 2]), "rl": played([0, 0, 0]),
                "cost_aware": played([2, 2, 1])}  # fmt: skip
    c = conclusion(summaries, episodes)
    assert c["policies"]["rl"]["one_verdict"] == "mounted"
    assert c["policies"]["cost_aware"]["one_verdict"] is None  # two abort verdicts: not one
    text = "\n".join(_conclusion_text("test", c, summaries))
    assert "rl: mean cost 2.900" in text and "one verdict for every episode** (mounted)" in text
    assert text.count("one verdict for every episode") == 1
    # the paired difference names what it is paired to and what its interval is:
    # rl costs 1.0 on every episode, full_length 1, 2 and 3, so the differences are 0, -1, -2
    m, lo, hi = c["policies"]["rl"]["paired_cost_difference"]
    assert m == pytest.approx(-1.0) and hi - m == pytest.approx(4.302653 / np.sqrt(3), rel=1e-5)
    assert f"paired cost difference to full_length -1.000 [95 % CI {lo:+.3f}, {hi:+.3f}]" in text
    assert text.splitlines()[-1] == "- threshold: not evaluated in this run"  # not in summaries
    # a collapsed policy that passes every criterion does not make the headline
    good = {
        "mean_cost": 1.0,
        "mounted_precision": 0.9,
        "jammed_recall": 1.0,
        "earliness_jammed": 0.1,
    }
    summaries["rl"] = summaries["cost_aware"] = good
    c = conclusion(summaries, episodes)
    assert [p for p, r in c["policies"].items() if r["all"]] == ["cost_aware"] and c["achieved"]
    episodes["cost_aware"] = played([2, 2, 2])
    assert not conclusion(summaries, episodes)["achieved"]


def test_the_report_leaves_its_results_as_they_are(trained, tmp_path):
    *_, results, folder, _ = trained
    before = json.dumps(results, default=float)
    write_report(results, tmp_path / "again.md")
    assert json.dumps(results, default=float) == before
    assert (tmp_path / "again.md").read_text() == (folder / "report.md").read_text()
    without = {k: v for k, v in results.items() if k != "conclusion"}
    with pytest.raises(ValueError, match="without a 'conclusion'"):
        write_report(without, tmp_path / "none.md")


def test_the_report_states_the_costs_it_was_charged_with(trained, tmp_path):
    *_, results, _, _ = trained
    default = write_report(results, tmp_path / "default.md").read_text()
    assert (
        f"plus {DEFAULT_COSTS.time_cost:g} per second waited and {DEFAULT_COSTS.damage_cost:g} per second screwed"
        in default
    )
    other = TaskCosts(time_cost=0.02, damage_cost=0.3)
    text = write_report(results, tmp_path / "other.md", costs=other).read_text()
    assert "plus 0.02 per second waited and 0.3 per second screwed" in text
    stride = results["choices"]["stride"]
    assert f"every {stride} samples ({stride * SAMPLE_PERIOD:.2f} s)" in text


def test_the_demo_writes_each_file_once(trained, tmp_path, monkeypatch):
    dataset, artifact, *_ = trained
    monkeypatch.setattr("collar_gym.sources.resolve_dataset", lambda data: dataset)
    monkeypatch.setattr(demo, "DEMO_CANDIDATES", {"tiny": {}})
    monkeypatch.setattr(demo, "train_classifier", lambda *args, **kwargs: artifact)
    after_evaluate = {}
    real_evaluate = demo.evaluate

    def spied(*args, **kwargs):
        results = real_evaluate(*args, **kwargs)
        after_evaluate.update(_files(tmp_path))
        return results

    monkeypatch.setattr(demo, "evaluate", spied)
    fresh = Dataset([make_episode(f"y{i}", o, length=300, seed=100 + i)
                     for i, o in enumerate(["mounted", "jammed", "not_mounted"])])  # fmt: skip
    monkeypatch.setattr(demo, "fresh_simulated_set", lambda n: fresh)
    results = demo.run_demo(
        tmp_path, rl_timesteps=64, sim_episodes=3, seed=3, progress=lambda _: None, pin_level="tiny"
    )
    assert {"results.json", "report.md", "rl/rl.json", "rl/model.zip"} <= set(after_evaluate)
    # the pin level ran before the evaluation, into its own folder, on the same sets
    assert {"pin_level/results.json", "pin_level/report.md"} <= set(after_evaluate)
    pin = json.loads((tmp_path / "pin_level" / "results.json").read_text())
    assert pin["protocol"]["profile"] == "tiny"
    assert pin["protocol"]["config"]["rl_seeds"] == [3]  # the demo's seed
    assert pin["sets"]["simulated"]["n_episodes"] == 3
    assert pin["sets"]["test"]["n_episodes"] == results["sets"]["test"]["n_episodes"]
    assert results["pin_level"]["sets"] == pin["sets"]
    assert results["meta"]["pin level"] == "benchmark profile tiny (pin_level/)"
    assert any(name.startswith("classifier/") for name in after_evaluate)
    # nothing the demo or evaluate wrote is written again by the demo's later steps
    assert _files(tmp_path) == after_evaluate
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved == json.loads(json.dumps(results, default=float))
    assert saved["candidates"]["chosen"] == "tiny" and "timings_s" in saved["meta"]
    report = (tmp_path / "report.md").read_text()
    assert "## Conclusion" in report and report.endswith(
        demo.candidates_section("tiny", results["candidates"]["validation"])
    )
    assert demo.pin_level_section(pin) in report
    # the pin level, the default formulation, comes before the single-attempt tables
    assert report.index("## At the level of a pin (`pin_level/`)") < report.index("## Test set")
    for name in ("Test", "Simulated"):
        assert f"### {name} set" in report
    assert "Best early policy **" in report


def test_the_demo_command_has_run_demo_s_defaults():
    from agents.cli.commands import demo_command

    command = inspect.signature(demo_command).parameters
    function = inspect.signature(demo.run_demo).parameters
    for name in ("rl_timesteps", "sim_episodes", "epochs", "seed"):
        assert command[name].default == function[name].default, name
    assert function["sim_episodes"].default == demo.SIM_EPISODES


def test_the_demo_skips_the_pin_level_without_a_fresh_set(trained, tmp_path, monkeypatch):
    dataset, artifact, *_ = trained
    monkeypatch.setattr("collar_gym.sources.resolve_dataset", lambda data: dataset)
    monkeypatch.setattr(demo, "DEMO_CANDIDATES", {"tiny": {}})
    monkeypatch.setattr(demo, "train_classifier", lambda *args, **kwargs: artifact)
    lines: list[str] = []
    results = demo.run_demo(
        tmp_path, rl_timesteps=64, sim_episodes=0, progress=lines.append, pin_level="tiny"
    )
    assert any(line.startswith("pin level: skipped") for line in lines)
    assert "pin_level" not in results and not (tmp_path / "pin_level").exists()
    assert results["meta"]["pin level"] == (
        "not run: it plays the fresh simulated set, and sim_episodes is 0"
    )


def test_the_demo_knows_at_once_when_the_training_split_is_too_small_for_the_pin_level():
    train, _ = level_dataset(per_class=12).train_test_split()
    assert demo.pin_level_skipped(train, 60, "tiny") is None  # 3 folds
    small, _ = level_dataset(per_class=4).train_test_split()
    reason = demo.pin_level_skipped(small, 60, "demo")
    assert reason.startswith("cross-fitting over 5 folds needs at least 5 training episodes")
    assert str(small.class_counts()) in reason
    assert demo.pin_level_skipped(train, 0, "tiny").endswith("sim_episodes is 0")


def test_demo_keeps_the_candidate_of_least_validation_cost():
    from agents.demo import choose_candidate
    from agents.validation import FittedPolicies

    def fitted(cost: float) -> FittedPolicies:
        return FittedPolicies(None, {}, None, 0.9, 1, scores={"cost_aware": {"mean_cost": cost}})

    assert choose_candidate({"a": fitted(1.2), "b": fitted(0.8), "c": fitted(0.9)}) == "b"
    assert choose_candidate({"a": fitted(0.8), "b": fitted(0.8)}) == "a"


def test_a_belief_agent_reads_the_calibration_it_learned_with(trained, tmp_path):
    from agents.experiment import _agent_belief

    _, artifact, rl_dir, *_ = trained
    factory = scorer_factory(artifact)
    learned = Belief(factory, temperature=2.5, bias=np.array([0.1, -0.2, 0.3]))
    rl.record_classifier(rl_dir, artifact, "classifier", learned)
    recorded = rl.recorded_belief(rl_dir / "model.zip", factory)
    assert recorded.temperature == 2.5 and recorded.bias.tolist() == [0.1, -0.2, 0.3]
    other = Belief(factory, temperature=1.1)  # what a run on other data would calibrate
    lines: list[str] = []
    played = _agent_belief(rl_dir, other, lines.append)
    assert (played.temperature, played.bias.tolist(), lines) == (2.5, [0.1, -0.2, 0.3], [])
    same = Belief(factory, temperature=2.5, bias=np.array([0.1, -0.2, 0.3]))
    assert _agent_belief(rl_dir, same, lines.append) is same  # its scored prefixes shared
    (rl_dir / "classifier.json").write_text('{"fingerprint": "x", "path": null}')
    assert _agent_belief(rl_dir, other, lines.append) is other  # saved before the record
    assert "records no calibration" in lines[0]


def test_evaluate_says_when_the_agent_learned_on_test_episodes(trained, tmp_path):
    dataset, artifact, rl_dir, validation, *_ = trained
    assert trained_ids(rl_dir / "model.zip") == validation.ids  # rl.train records them
    leaky = tmp_path / "rl"
    shutil.copytree(rl_dir, leaky)
    # its own classifier's record (another test of the module leaves another's in rl_dir)
    rl.record_classifier(leaky, artifact, "classifier", Belief(scorer_factory(artifact)))
    test_ids = dataset.split("test").ids
    (leaky / EPISODES_FILE).write_text(json.dumps({"dataset": None, "ids": test_ids[:2]}))
    lines: list[str] = []
    evaluate(artifact, dataset, tmp_path / "eval", leaky, progress=lines.append)
    said = [line for line in lines if "learned on" in line or "records no classifier" in line]
    assert said == [
        f"note: the RL agent learned on 2 of the test split's episodes "
        f"({', '.join(sorted(test_ids[:2]))}): its test figures are not held out"
    ]
    # a run saved before the classifier's record: played, and said to be unchecked
    (leaky / rl.CLASSIFIER_FILE).unlink()
    lines.clear()
    evaluate(artifact, dataset, tmp_path / "eval2", leaky, progress=lines.append)
    assert (
        f"note: {leaky} records no classifier (classifier.json): the agent's belief is this classifier's, unchecked"
        in lines
    )
    (leaky / EPISODES_FILE).write_text('{"ids": "x"}')
    with pytest.raises(ValueError, match=r"episodes\.json: not a record of episodes"):
        trained_ids(leaky)


def test_train_rl_records_its_classifier_before_training(trained, tmp_path, monkeypatch):
    # it wrote classifier.json after training: the checkpoints of a run stopped before the
    # end (here by a full disk as the model is saved) were played on any classifier unchecked
    from typer.testing import CliRunner

    import agents.common.rl_config
    from agents.cli import app
    from collar_gym.data import write_dataset

    dataset, artifact, *_ = trained
    data = write_dataset(dataset, tmp_path / "data")
    classifier = artifact.save(tmp_path / "classifier")

    save_model = agents.common.rl_config.save_model

    def full_disk(model, path):  # the checkpoints are written, the final model is not
        if Path(path).name == "model.zip":
            raise OSError(28, "No space left on device")
        return save_model(model, path)

    monkeypatch.setattr(agents.common.rl_config, "save_model", full_disk)
    out = tmp_path / "rl"
    args = ["agents", "train-rl", "--classifier", str(classifier), "--data", str(data),
            "--timesteps", "64", "--n-envs", "1", "--checkpoint-freq", "32", "--out", str(out)]  # fmt: skip
    result = CliRunner().invoke(app, args)
    assert isinstance(result.exception, OSError) and not (out / "model.zip").exists()
    checkpoint = sorted((out / "checkpoints").glob("ppo_*_steps.zip"))[0]
    assert rl.check_classifier(checkpoint, artifact)
    other, _ = _another_artifact(dataset)
    with pytest.raises(ValueError, match="learned on the belief of another classifier"):
        rl.check_classifier(checkpoint, other)


def test_a_run_that_fails_while_saving_a_checkpoint_leaves_no_half_checkpoint(
    trained, tmp_path, monkeypatch
):
    # SB3's CheckpointCallback wrote the zip in place: a run killed or out of disk while it
    # saved left half a model under the checkpoint's name, which loads as a broken zip
    from stable_baselines3 import PPO
    from typer.testing import CliRunner

    from agents.cli import app
    from collar_gym.data import write_dataset

    dataset, artifact, *_ = trained
    data = write_dataset(dataset, tmp_path / "data")
    classifier = artifact.save(tmp_path / "classifier")

    def half_written(self, path, *args, **kwargs):
        with (
            open(path, "wb") if isinstance(path, (str, Path)) else contextlib.nullcontext(path) as f
        ):
            f.write(b"PK\x03\x04 half a zip")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(PPO, "save", half_written)
    out = tmp_path / "rl"
    args = ["agents", "train-rl", "--classifier", str(classifier), "--data", str(data),
            "--timesteps", "64", "--n-envs", "1", "--checkpoint-freq", "32", "--out", str(out)]  # fmt: skip
    result = CliRunner().invoke(app, args)
    assert isinstance(result.exception, OSError), result.output
    assert (out / "checkpoints").is_dir()
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == []  # no half file, no tmp


def test_evaluate_refuses_a_window_agent_of_another_window_before_anything(trained, tmp_path):
    # it fitted every policy, replacing the folder's earlier run, and failed at the agent's
    # first step
    from typer.testing import CliRunner

    from agents.cli import app
    from collar_gym.data import write_dataset

    dataset, artifact, *_ = trained
    data = write_dataset(dataset, tmp_path / "data")
    classifier = artifact.save(tmp_path / "classifier")
    agent = tmp_path / "rl"
    config = rl.RLConfig(algo="dqn", observation="window", window=32, stride=STRIDE,
                         total_timesteps=8, n_envs=1, checkpoint_freq=0)  # fmt: skip
    rl.train(dataset, config, agent, progress_bar=False)
    out = tmp_path / "eval"
    args = ["agents", "evaluate", "--classifier", str(classifier), "--data", str(data),
            "--rl", str(agent), "--out", str(out)]  # fmt: skip
    result = CliRunner().invoke(app, args)
    assert isinstance(result.exception, ValueError) and not out.exists()
    assert f"{agent}: the agent learned on windows of 32 samples" in str(result.exception)
    assert f"agents evaluate shows windows of {WINDOW}" in str(result.exception)


def test_the_demo_says_which_candidate_it_trains_and_its_imbalance_treatment():
    train, _ = level_dataset(per_class=6).train_test_split()
    fit, _ = split_validation(train)
    settings = {"model": "mlp", "params": {"n_layers": 1, "n_units": 8}, "epochs": 1,
                "treatment": "balanced", "prefix_augmentation": 0.5}  # fmt: skip
    lines: list[str] = []
    demo.train_classifier(fit, progress=lines.append, settings=settings, name="mlp-balanced")
    assert lines[0].startswith(
        "classifier mlp-balanced: mlp (class weights none, treatment balanced)"
    )
    assert lines[0].endswith(f"for at most 1 epochs on {len(fit)} episodes")
