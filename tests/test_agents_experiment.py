"""The evaluation pipeline end to end on a tiny real classifier: files, keys, no peeking."""

from __future__ import annotations

import json

import pytest
import torch

from agents import rl
from agents.experiment import evaluate, scorer_factory
from agents.validation import STRIDE, WINDOW, calibrated_belief, make_eval_env, split_validation
from classifiers.artifacts import train_artifact
from classifiers.estimator import TimeSeriesClassifier
from collar_gym.preprocessing import Pipeline
from tests.support.agents import level_dataset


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
    rl.train(dataset, config, out, belief=belief, episodes=validation.ids, progress_bar=False)
    return dataset, artifact, out, validation


def test_evaluate_writes_results_figures_and_report(trained, tmp_path):
    dataset, artifact, rl_dir, validation = trained
    results = evaluate(
        artifact, dataset, tmp_path, rl_dir, simulated=validation, progress=lambda _: None
    )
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
    # no peeking: the threshold was chosen among the grid on validation; test only evaluated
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
    assert isinstance(results["conclusion"]["test"]["achieved"], bool)


def test_demo_keeps_the_candidate_of_least_validation_cost():
    from agents.demo import choose_candidate
    from agents.validation import FittedPolicies

    def fitted(cost: float) -> FittedPolicies:
        return FittedPolicies(None, {}, None, 0.9, 1, scores={"cost_aware": {"mean_cost": cost}})

    assert choose_candidate({"a": fitted(1.2), "b": fitted(0.8), "c": fitted(0.9)}) == "b"
    assert choose_candidate({"a": fitted(0.8), "b": fitted(0.8)}) == "a"
