"""Every policy choice fitted on validation data: a part of the training split, never the test.

The dataset's training split is cut once more (stratified, :data:`VALIDATION_SEED`):
the classifier trains on :data:`1 - VALIDATION_SIZE` of it; the rest, the validation
episodes, is replayed through ``CollarScrew-v0`` to record the classifier's beliefs, and
from those traces come the calibration temperature, the cost-aware policy's waiting
cost and the threshold policy's (threshold, k), chosen as the pair of least mean task
cost on validation. The test episodes are only ever evaluated (:mod:`agents.evaluation`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import gymnasium as gym
import numpy as np

from agents.calibration import calibrate
from agents.common.belief import Belief
from agents.common.policies import VerdictPolicy
from agents.evaluation import run_policy, summarise
from agents.policies import (
    AlwaysMountedPolicy,
    CostAwarePolicy,
    FullLengthPolicy,
    OraclePolicy,
    ThresholdPolicy,
    WaitingCost,
)
from agents.stopping.threshold import THRESHOLDS
from agents.traces import BeliefTrace, record_traces
from collar_gym.costs import DEFAULT_COSTS, TaskCosts
from collar_gym.data import Dataset

#: Seed and share of the validation part cut from the training split.
VALIDATION_SEED = 1
VALIDATION_SIZE = 0.25
#: The ks of the (threshold, k) grid searched on validation (and swept on test for the
#: figure); the thresholds are the pin-level sweep's.
KS: tuple[int, ...] = (1, 3)
#: The figures kept of each policy's validation run (:attr:`FittedPolicies.scores`).
VALIDATION_FIGURES: tuple[str, ...] = (
    "mean_cost",
    "mounted_precision",
    "jammed_recall",
    "earliness",
)
#: Environment steps of 25 samples (0.3 s) for every policy: the same decision points for all.
STRIDE = 25
WINDOW = 64


def split_validation(train: Dataset) -> tuple[Dataset, Dataset]:
    """The classifier's training part and the validation part of a training split."""
    return train.train_test_split(seed=VALIDATION_SEED, test_size=VALIDATION_SIZE)


def alongside(dataset: Dataset, fresh: Dataset) -> Dataset:
    """``dataset`` with ``fresh`` episodes appended (ids prefixed ``fresh-``).

    Replayed with ``split="all"`` and the fresh ids, the fresh episodes are observed with
    statistics fitted mostly on ``dataset``'s episodes, close to those of its training split.
    """
    renamed = [replace(e, id=f"fresh-{e.id}") for e in fresh]
    return Dataset(list(dataset) + renamed, dataset.root)


def make_eval_env(
    dataset: Dataset, split: str = "all", costs: TaskCosts = DEFAULT_COSTS
) -> gym.Env:
    """The environment every policy is fitted and evaluated on (stride :data:`STRIDE`)."""
    return gym.make(
        "CollarScrew-v0", dataset=dataset, split=split, stride=STRIDE, window=WINDOW, costs=costs
    )


@dataclass
class FittedPolicies:
    """The policies and what was fitted for them on validation.

    :param belief: the calibrated belief shared by the classifier policies.
    :param calibration: temperature and ECE / NLL before and after, on validation.
    :param waiting: the cost-aware policy's waiting cost.
    :param threshold: the chosen probability threshold.
    :param k: the chosen number of consecutive steps.
    :param search: validation mean cost of every (threshold, k) tried.
    :param scores: validation figures of the cost-aware and full-length policies (in-sample:
        the calibration and the waiting cost were fitted on these episodes).
    """

    belief: Belief
    calibration: dict
    waiting: WaitingCost
    threshold: float
    k: int
    search: list[dict] = field(default_factory=list)
    scores: dict[str, dict] = field(default_factory=dict)

    def policies(self, extra: list[VerdictPolicy] | None = None) -> list[VerdictPolicy]:
        """The policies to compare: classifier-based, baselines, then ``extra`` (the RL agent)."""
        return [
            ThresholdPolicy(self.belief, self.threshold, self.k),
            CostAwarePolicy(self.belief, self.waiting),
            FullLengthPolicy(self.belief),
            FullLengthPolicy(self.belief, self.waiting.costs),
            AlwaysMountedPolicy(),
            OraclePolicy(),
            *(extra or []),
        ]


def calibrated_belief(
    scorer_factory: Callable,
    env: gym.Env,
    validation: Dataset,
    progress: Callable[[str], None] = print,
) -> tuple[Belief, list[BeliefTrace], dict]:
    """The classifier's belief, its calibration fitted on validation episodes.

    :param scorer_factory: makes the classifier's online scorer (one per environment).
    :param env: the environment replaying the training split, which holds the validation
        episodes (``make_eval_env(dataset, "train", costs)``); the caller closes it.
    :param validation: the validation episodes (part of the training split).
    :param progress: receives one line per stage.
    :return: the calibrated belief, the validation traces, and the calibration report.
    """
    belief = Belief(scorer_factory)
    progress(f"validation: recording the classifier's beliefs on {len(validation)} episodes")
    traces = record_traces(env, belief, validation.ids, progress)
    calibration = calibrate(traces)
    belief.temperature, belief.bias = calibration["temperature"], np.asarray(calibration["bias"])
    progress(
        f"calibration: temperature {calibration['temperature']:.3f}, class bias "
        f"{np.round(calibration['bias'], 3).tolist()}; ECE {calibration['ece_before']:.3f} -> "
        f"{calibration['ece_after']:.3f} on validation (temperature alone: "
        f"{calibration['ece_temperature_only']:.3f})"
    )
    return belief, traces, calibration


def fit_policies(
    scorer_factory: Callable,
    dataset: Dataset,
    validation: Dataset,
    costs: TaskCosts = DEFAULT_COSTS,
    progress: Callable[[str], None] = print,
) -> FittedPolicies:
    """Calibrate, fit the waiting cost and choose (threshold, k), all on validation episodes.

    :param scorer_factory: makes the classifier's online scorer (one per environment).
    :param dataset: the whole dataset (the environment replays its training split).
    :param validation: the validation episodes (part of the training split).
    :param costs: the task's costs.
    :param progress: receives one line per stage.
    """
    env = make_eval_env(dataset, "train", costs)
    belief, traces, calibration = calibrated_belief(scorer_factory, env, validation, progress)
    waiting = WaitingCost.from_traces(traces, belief.calibrate, costs)
    search = []
    for threshold in THRESHOLDS:
        for k in KS:
            s = summarise(
                run_policy(env, ThresholdPolicy(belief, threshold, k), validation.ids), costs
            )
            search.append(
                {
                    "threshold": threshold,
                    "k": k,
                    "mean_cost": s["mean_cost"],
                    "earliness": s["earliness"],
                }
            )
    scores = {}
    for policy in (CostAwarePolicy(belief, waiting), FullLengthPolicy(belief)):
        s = summarise(run_policy(env, policy, validation.ids), costs)
        scores[policy.name] = {k: s[k] for k in VALIDATION_FIGURES}
    env.close()
    best = min(search, key=lambda r: (r["mean_cost"], -r["threshold"]))
    progress(
        f"threshold policy: chose threshold {best['threshold']} and k={best['k']} "
        f"(validation mean cost {best['mean_cost']:.3f}); validation mean cost: "
        + ", ".join(f"{name} {s['mean_cost']:.3f}" for name, s in scores.items())
    )
    return FittedPolicies(
        belief, calibration, waiting, best["threshold"], best["k"], search, scores
    )
