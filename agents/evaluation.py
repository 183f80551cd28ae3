"""Run policies on the same episodes and measure what their decisions cost.

:func:`run_policy` plays a policy on every episode of an environment's dataset, in
dataset order (``reset(options={"episode": id})``), so every policy sees the same
episodes; :func:`summarise` turns the per-episode results into the task's numbers:

- ``mean_cost`` (verdict + time + damage, what the environment's reward charges) with
  a 95 % t confidence interval ``cost_ci95``, and each term's mean;
- :func:`classifiers.metrics.task_metrics` of the verdicts: ``mounted_precision``,
  ``jammed_recall``, every class's precision and recall, ``accuracy``...;
- ``detection_time``: per class, the decision times (s) of the episodes of that class
  that were called correctly: ``mean``, ``median``, ``p90``, ``n``;
- ``jam_onset_delay``: for jams with a known onset called "jammed", decision time
  minus onset (s);
- ``earliness``: mean fraction of the recording seen when deciding (1 for decisions at
  the end), overall and per true class (``earliness_<class>``), and ``harmonic_mean``:
  2·acc·(1 − earliness) / (acc + 1 − earliness), as in the early-classification literature;
- ``abort_rate``: the fraction of attempts the robot aborts (verdict not mounted or jammed).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
from scipy import stats

from agents.common.env_access import current_episode, episode_ids
from agents.common.policies import VerdictPolicy
from classifiers.metrics import task_metrics
from collar_gym.costs import DEFAULT_COSTS, TaskCosts
from collar_gym.data import CLASSES, Outcome

#: The environment's cost terms, reported in ``info`` at every step.
COST_TERMS: tuple[str, ...] = ("cost_verdict", "cost_time", "cost_damage")


@dataclass(frozen=True)
class EpisodeResult:
    """What one policy decided on one episode and what it cost.

    :param episode_id: the episode.
    :param label: its true class index.
    :param verdict: the class committed (0 also when the recording ended undecided).
    :param decision_time: seconds from the first sample to the newest when the verdict was
        given.
    :param duration: seconds of the whole recording.
    :param cost_verdict: the cost matrix's entry.
    :param cost_time: the cost of the time spent.
    :param cost_damage: the cost of screwing on after a jam's onset.
    :param onset: the jam's onset, seconds from the first sample (as ``decision_time``),
        when known.
    """

    episode_id: str
    label: int
    verdict: int
    decision_time: float
    duration: float
    cost_verdict: float
    cost_time: float
    cost_damage: float
    onset: float | None = None

    @property
    def cost(self) -> float:
        return self.cost_verdict + self.cost_time + self.cost_damage

    @property
    def earliness(self) -> float:
        """Fraction of the recording seen when deciding."""
        return min(1.0, self.decision_time / self.duration) if self.duration > 0 else 1.0


def _spread(values: Sequence[float]) -> dict[str, float | int | None]:
    v = np.asarray(values, dtype=np.float64)
    if not len(v):
        return {"mean": None, "median": None, "p90": None, "n": 0}
    return {
        "mean": float(v.mean()),
        "median": float(np.median(v)),
        "p90": float(np.percentile(v, 90)),
        "n": int(len(v)),
    }


def mean_ci(values: Sequence[float], level: float = 0.95) -> tuple[float, float, float]:
    """Mean and its two-sided t confidence interval.

    :param values: the per-episode costs.
    :param level: the interval's coverage.
    :return: (mean, low, high); low = high = mean for fewer than two values.
    """
    v = np.asarray(values, dtype=np.float64)
    mean = float(v.mean()) if len(v) else float("nan")
    if len(v) < 2:
        return mean, mean, mean
    half = float(stats.t.ppf(0.5 + level / 2, len(v) - 1) * v.std(ddof=1) / np.sqrt(len(v)))
    return mean, mean - half, mean + half


def summarise(results: Sequence[EpisodeResult], costs: TaskCosts = DEFAULT_COSTS) -> dict:
    """The task's numbers for one policy's results (see the module docstring)."""
    if not results:
        raise ValueError("no episode results to summarise")
    labels = np.array([r.label for r in results])
    verdicts = np.array([r.verdict for r in results])
    mean, low, high = mean_ci([r.cost for r in results])
    out: dict = {
        "n_episodes": len(results),
        "mean_cost": mean,
        "cost_ci95": [low, high],
        "mean_cost_verdict": float(np.mean([r.cost_verdict for r in results])),
        "mean_cost_time": float(np.mean([r.cost_time for r in results])),
        "mean_cost_damage": float(np.mean([r.cost_damage for r in results])),
    }
    out.update(task_metrics(labels, verdicts, costs))
    out["detection_time"] = {
        c: _spread([r.decision_time for r in results if r.label == i and r.verdict == i])
        for i, c in enumerate(CLASSES)
    }
    jam = Outcome.JAMMED.code
    out["jam_onset_delay"] = _spread(
        [
            r.decision_time - r.onset
            for r in results
            if r.label == jam == r.verdict and r.onset is not None
        ]
    )
    earliness = np.array([r.earliness for r in results])
    out["earliness"] = float(earliness.mean())
    for i, c in enumerate(CLASSES):
        out[f"earliness_{c}"] = (
            float(earliness[labels == i].mean()) if np.any(labels == i) else None
        )
    acc, late = out["accuracy"], 1.0 - out["earliness"]
    out["harmonic_mean"] = float(2 * acc * late / (acc + late)) if acc + late > 0 else 0.0
    out["abort_rate"] = float(np.mean(verdicts != Outcome.MOUNTED.code))
    return out


def results_table(results: Sequence[EpisodeResult]) -> list[dict]:
    """Per-episode results as plain dicts (for results.json)."""
    return [asdict(r) | {"cost": r.cost} for r in results]


def run_policy(
    env, policy: VerdictPolicy, episodes: Sequence[str] | None = None
) -> list[EpisodeResult]:
    """Play ``policy`` on each episode of ``env`` once, in dataset order.

    The cost terms are the environment's own (``info["cost_verdict"]``, ``"cost_time"``,
    ``"cost_damage"``, summed over the steps), so a policy is charged exactly what its
    reward says.

    :param env: a ``CollarScrew-v0`` environment on the replay source.
    :param policy: the policy; it is bound to ``env`` first.
    :param episodes: episode ids to play (default: every episode of the environment's split).
    """
    policy.bind(env)
    results = []
    for episode_id in episode_ids(env) if episodes is None else episodes:
        obs, info = env.reset(options={"episode": episode_id})
        state, start, done = None, True, False
        terms = dict.fromkeys(COST_TERMS, 0.0)
        while not done:
            action, state = policy.predict(obs, state, episode_start=np.array([start]))
            start = False
            obs, _, terminated, truncated, info = env.step(action)
            for term in COST_TERMS:
                terms[term] += float(info[term])
            done = terminated or truncated
        episode = current_episode(env)
        results.append(
            EpisodeResult(
                episode_id=episode.id,
                label=episode.label,
                verdict=Outcome(info["verdict"]).code,
                decision_time=float(info["decision_time"]),
                duration=episode.duration,
                onset=episode.since_start("jam_onset"),
                **terms,
            )
        )
    return results


def evaluate_policies(
    env,
    policies: Sequence[VerdictPolicy],
    costs: TaskCosts = DEFAULT_COSTS,
    progress=print,
    ids: Sequence[str] | None = None,
) -> tuple[dict[str, dict], dict[str, list[EpisodeResult]]]:
    """Every policy on the same episodes: summaries and per-episode results by policy name.

    :param ids: the episode ids (default: every episode of the environment's split).
    """
    summaries, episodes = {}, {}
    for policy in policies:
        results = run_policy(env, policy, ids)
        summaries[policy.name] = summarise(results, costs)
        episodes[policy.name] = results
        s = summaries[policy.name]
        progress(
            f"  {policy.name:<15} cost {s['mean_cost']:.3f}  mounted precision {s['mounted_precision']:.2f}  "
            f"jammed recall {s['jammed_recall']:.2f}  earliness {s['earliness']:.2f}"
        )
    return summaries, episodes


def sweep_thresholds(
    env,
    make_policy,
    thresholds: Sequence[float],
    costs: TaskCosts = DEFAULT_COSTS,
    ids: Sequence[str] | None = None,
) -> list[dict]:
    """The cost-versus-earliness curve: a threshold policy's results for each threshold.

    :param make_policy: ``threshold -> policy``.
    :param ids: the episode ids (default: every episode of the environment's split).
    :return: one dict per threshold: ``threshold``, ``mean_cost``, ``earliness``,
        ``mounted_precision``, ``jammed_recall``.
    """
    curve = []
    for threshold in thresholds:
        s = summarise(run_policy(env, make_policy(threshold), ids), costs)
        curve.append(
            {"threshold": threshold}
            | {k: s[k] for k in ("mean_cost", "earliness", "mounted_precision", "jammed_recall")}
        )
    return curve
