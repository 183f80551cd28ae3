"""From a trained classifier to the comparison of every policy: what ``agents evaluate`` runs.

:func:`evaluate` cuts the dataset's training split into the classifier's part and the
validation part (:func:`agents.validation.split_validation`), fits every policy choice on
validation, then plays every policy (and the RL agent, if given) on the same episodes:
the test split by replay, and a freshly simulated set when given. It writes
``results.json``, the figures and ``report.md`` to ``out``, each once (a caller with more to
report, like the demo, hands it in: ``extra``, ``sections``, ``lead``).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from agents import figures, rl
from agents.common.belief import Belief
from agents.common.rl_config import trained_ids
from agents.evaluation import evaluate_policies, results_table, sweep_thresholds
from agents.policies import ThresholdPolicy
from agents.report import conclusions, write_report
from agents.validation import (
    STRIDE,
    THRESHOLDS,
    FittedPolicies,
    alongside,
    fit_policies,
    make_eval_env,
    split_validation,
)
from classifiers.artifacts import Artifact
from classifiers.online import OnlineScorer
from collar_gym.costs import DEFAULT_COSTS, TaskCosts
from collar_gym.data import FT_CHANNELS, Dataset


class ScorerFactory:
    """Makes a fresh online scorer of ``artifact`` on a stream of ``channels`` (in that order).

    :param artifact: the trained classifier.
    :param channels: the stream's columns, as the environment observes them.
    :raises ValueError: when the stream lacks a channel the classifier needs.
    """

    def __init__(self, artifact: Artifact, channels: Sequence[str] = FT_CHANNELS) -> None:
        missing = [c for c in artifact.required_channels if c not in channels]
        if missing:
            raise ValueError(
                f"the classifier needs channels {list(artifact.required_channels)}; the stream "
                f"has {list(channels)} (missing {missing})"
            )
        self.artifact = artifact
        #: The stream's columns, in order (:class:`~agents.common.belief.Belief` checks them
        #: against the environment's).
        self.channels = tuple(channels)

    def __call__(self) -> OnlineScorer:
        return OnlineScorer(self.artifact, self.channels)


def scorer_factory(artifact: Artifact, channels: Sequence[str] = FT_CHANNELS) -> ScorerFactory:
    """Makes a fresh online scorer of ``artifact`` on a stream of ``channels``."""
    return ScorerFactory(artifact, channels)


def evaluate(
    artifact: Artifact,
    dataset: Dataset,
    out: str | Path,
    rl_dir: str | Path | None = None,
    simulated: Dataset | None = None,
    costs: TaskCosts = DEFAULT_COSTS,
    progress: Callable[[str], None] = print,
    meta: dict | None = None,
    fitted: FittedPolicies | None = None,
    extra: dict | None = None,
    sections: Sequence[str] = (),
    lead: Sequence[str] = (),
) -> dict:
    """Fit the policies on validation, evaluate them all, write results, figures and report.

    :param artifact: the trained classifier (trained on the classifier part of the training split).
    :param dataset: the whole dataset (its test split is evaluated).
    :param out: the output folder.
    :param rl_dir: a folder written by :func:`agents.rl.train`, or None for no RL agent.
    :param simulated: a fresh simulated set to evaluate on as well (replayed whole).
    :param costs: the task's costs.
    :param progress: receives progress lines.
    :param meta: extra facts for the report (data source, timings...).
    :param fitted: policies already fitted on this dataset's validation part (else fitted here).
    :param extra: more entries for the results (the demo's classifier candidates).
    :param sections: Markdown appended to the report (the demo's candidates table).
    :param lead: Markdown placed before the report's single-attempt tables (the demo's pin level).
    :return: the results (what ``results.json`` holds). ``results.json``, ``report.md`` and
        the figures are written once, here.
    """
    started = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if fitted is None:
        train, _ = dataset.train_test_split()
        _, validation = split_validation(train)
        fitted = fit_policies(scorer_factory(artifact), dataset, validation, costs, progress)
    agents_rl = []
    if rl_dir is not None:
        model, config = rl.load(rl_dir, env_id="CollarScrew-v0")
        belief = None
        if config.observation == "belief":
            if not rl.check_classifier(rl_dir, artifact):
                progress(
                    f"note: {rl_dir} records no classifier ({rl.CLASSIFIER_FILE}): the agent's "
                    "belief is this classifier's, unchecked"
                )
            belief = _agent_belief(rl_dir, fitted.belief, progress)
        seen = set(trained_ids(rl_dir) or ()) & set(dataset.split("test").ids)
        if seen:
            progress(
                f"note: the RL agent learned on {len(seen)} of the test split's episodes "
                f"({', '.join(sorted(seen)[:3])}{', ...' if len(seen) > 3 else ''}): its "
                "test figures are not held out"
            )
        if config.stride != STRIDE:
            progress(
                f"note: the RL agent was trained with stride {config.stride}, evaluated at {STRIDE}"
            )
        agents_rl.append(rl.RLPolicy(model, config, belief=belief))
    policies = fitted.policies(agents_rl)
    sets = {"test": (dataset, "test", None)}
    if simulated is not None:
        both = alongside(dataset, simulated)
        sets["simulated"] = (both, "all", both.ids[len(dataset) :])
    results: dict = {
        "policies": {},
        "sets": {},
        "calibration": fitted.calibration,
        "choices": {
            "threshold": fitted.threshold,
            "k": fitted.k,
            "search": fitted.search,
            "validation_scores": fitted.scores,
            "stride": STRIDE,
        },
        "episodes": {},
    }
    for name, (data, split, ids) in sets.items():
        env = make_eval_env(data, split, costs)
        n = len(env.unwrapped.dataset) if ids is None else len(ids)
        progress(f"evaluating {len(policies)} policies on the {name} set ({n} episodes)")
        summaries, episodes = evaluate_policies(env, policies, costs, progress, ids)
        progress(f"  sweeping thresholds {THRESHOLDS} (k={fitted.k}) on the {name} set")
        curve = sweep_thresholds(
            env, lambda t: ThresholdPolicy(fitted.belief, t, fitted.k), THRESHOLDS, costs, ids
        )
        env.close()
        results["sets"][name] = {"n_episodes": n, "policies": summaries, "sweep": curve}
        results["episodes"][name] = {p: results_table(r) for p, r in episodes.items()}
        figures.detection_histograms(
            episodes, out / f"detection_times_{name}.png", f"time to detection, {name} set"
        )
        shown = {
            k: summaries[k]
            for k in (
                "rl",
                "full_length",
                "full_length_bayes",
                "cost_aware",
                "threshold",
                "always_mounted",
                "oracle",  # the bound: the true outcome at the first sample
            )
            if k in summaries
        }
        figures.cost_earliness(
            curve,
            shown,
            out / f"cost_vs_earliness_{name}.png",
            f"cost versus earliness, {name} set",
        )
    results["policies"] = results["sets"]["test"]["policies"]
    results["meta"] = dict(meta or {}) | {"evaluation_seconds": time.perf_counter() - started}
    results["conclusion"] = conclusions(results)
    results |= extra or {}
    write_report(results, out / "report.md", sections, costs, lead)
    (out / "results.json").write_text(json.dumps(results, indent=2, default=float))
    progress(f"wrote {out / 'results.json'}, {out / 'report.md'} and figures")
    return results


def _agent_belief(rl_dir: Path, fitted: Belief, progress: Callable[[str], None]) -> Belief:
    """The belief an RL agent observes: its classifier's calibrated as when it learned (the
    folder's record), else, for a run saved before the record held it, this run's."""
    recorded = rl.recorded_belief(rl_dir, fitted.scorer_factory)
    if recorded is None:
        progress(f"note: {rl_dir} records no calibration: the agent reads this run's belief")
        return fitted

    def calibration(belief: Belief) -> tuple:
        return belief.temperature, None if belief.bias is None else tuple(belief.bias)

    # the same calibration: share the prefixes the evaluation's belief has scored
    return fitted if calibration(recorded) == calibration(fitted) else recorded
