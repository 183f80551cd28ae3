"""What a rule's decisions cost, and the benchmark's figures for them.

:func:`score` charges each episode's decision under both formulations of
:class:`~agents.stopping.Formulation` and summarises them with
:func:`agents.evaluation.summarise` (mounted precision, jammed recall, every class's
recall, earliness, harmonic mean, abort rate, jam delay after onset, detection times;
``undefined``: the metrics among them that are a zero division settled as 0, such as the
mounted precision of a policy that never says "mounted",
:func:`classifiers.metrics.undefined_metrics`),
with ``mean_cost``, ``cost_ci95``, ``mean_attempts`` and ``manual_rework_rate`` per pin
at the pin level (pin ``i`` starts with episode ``i``; its retries, uniform draws from the
set, integrated out exactly by :meth:`~agents.stopping.Formulation.expected_pins`, so
the figures carry no retry seed's noise) and ``mean_cost``, ``cost_ci95`` per attempt for
the single-attempt costs. Classification figures are over the set's episodes (each pin's
first attempt). :func:`jam_visibility` says how soon after a jam's onset the belief itself
shows it at a level of the jam probability: no rule that calls "jammed" only at or above
that level catches more jams by then.
"""

from __future__ import annotations

import numpy as np

from agents.evaluation import EpisodeResult, mean_ci, summarise
from agents.stopping import Formulation, PinExpectation, decision_times
from agents.trace_arrays import TraceArrays
from classifiers.metrics import undefined_metrics
from collar_gym.costs import JAMMED, MOUNTED, TaskCosts


def episode_results(
    traces: TraceArrays, verdicts: np.ndarray, times: np.ndarray, formulation: Formulation
) -> list[EpisodeResult]:
    """The decisions as :class:`~agents.evaluation.EpisodeResult` (single-attempt cost terms)."""
    line = formulation.line
    matrix = line.single_attempt_matrix()
    onset = traces.onset
    past = np.where(np.isnan(onset), 0.0, np.maximum(0.0, times - np.nan_to_num(onset)))
    return [
        EpisodeResult(
            episode_id=traces.ids[i],
            label=int(traces.labels[i]),
            verdict=int(verdicts[i]),
            decision_time=float(times[i]),
            duration=float(traces.duration[i]),
            cost_verdict=float(matrix[traces.labels[i], verdicts[i]]),
            cost_time=float(line.time_cost * times[i]),
            cost_damage=float(line.damage_cost * past[i]),
            onset=None if np.isnan(onset[i]) else float(onset[i]),
        )  # fmt: skip
        for i in range(len(traces))
    ]


def pin_expectation(
    traces: TraceArrays, steps: np.ndarray, verdicts: np.ndarray, formulation: Formulation
) -> PinExpectation:
    """The pins' costs with the retries integrated out, from (K, N) decision steps and
    verdicts, row ``k`` each episode's decision as a pin's attempt ``k``
    (:meth:`~agents.stopping.Formulation.expected_pins`)."""
    times = np.array([decision_times(traces, s) for s in steps])
    return formulation.expected_pins(traces, verdicts, times)


def score(
    traces: TraceArrays,
    steps: np.ndarray,
    verdicts: np.ndarray,
    formulation: Formulation,
    retries: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[dict, np.ndarray]:
    """The summary of decisions on ``traces`` and the per-pin (or per-attempt) costs.

    :param steps: each episode's decision step as a pin's first attempt; ``verdicts``: its
        verdict. The classification figures are theirs.
    :param retries: (pin level) ``(steps, verdicts)``, each (max_aborts - 1, N): the
        decision on each episode as the pin's attempt ``k + 1``, for a policy that reads the
        aborts so far (:func:`agents.rl_line.agent_decisions`). None: every attempt is
        decided as a first one.
    :return: the summary, and per pin :attr:`PinExpectation.costs
        <agents.stopping.PinExpectation.costs>` (whose differences pair two policies) or
        per attempt the cost.
    """
    times = decision_times(traces, steps)
    results = episode_results(traces, verdicts, times, formulation)
    line = formulation.line
    summary = summarise(
        results, TaskCosts(line.single_attempt_matrix(), line.time_cost, line.damage_cost)
    )
    # a zero division settled as 0 (no "mounted" verdict: mounted precision) is no measured 0
    summary["undefined"] = undefined_metrics(summary["confusion"])
    if formulation.name == "pin":
        every_steps, every_verdicts = steps[None], verdicts[None]
        if retries is not None:
            every_steps = np.concatenate([every_steps, retries[0]])
            every_verdicts = np.concatenate([every_verdicts, retries[1]])
        expected = pin_expectation(traces, every_steps, every_verdicts, formulation)
        costs = expected.costs
        summary["mean_attempts"] = expected.mean_attempts
        summary["manual_rework_rate"] = expected.manual_rework_rate
    elif retries is not None:
        raise ValueError("retries are decided at the pin level: use Formulation('pin')")
    else:
        costs = np.array([r.cost for r in results])
    mean, low, high = mean_ci(costs)
    summary["mean_cost"], summary["cost_ci95"] = mean, [low, high]
    return summary, costs


def paired(costs: np.ndarray, reference: np.ndarray) -> list[float]:
    """Mean paired cost difference to ``reference`` and its 95 % t interval."""
    return list(mean_ci(np.asarray(costs) - np.asarray(reference)))


#: Seconds after a jam's onset at which :func:`jam_visibility` looks, and its jam probabilities.
VISIBILITY_AFTER_S: tuple[float, ...] = (0.0, 2.0, 8.0)
VISIBILITY_LEVELS: tuple[float, ...] = (0.3, 0.5)


def jam_visibility(
    traces: TraceArrays, level: float = 0.5, after_s: tuple[float, ...] = VISIBILITY_AFTER_S
) -> dict:
    """How soon the calibrated belief shows the jams at ``level`` of the jam probability.

    A jam is *shown* by a step when the calibrated jam probability has reached ``level`` at
    some step from the first contact to it; a rule that calls "jammed" only on such
    evidence cannot catch a jam sooner.

    :param level: the jam probability that counts as showing a jam.
    :param after_s: seconds after the onset (each jam's last step where its recording ends
        sooner).
    :return: ``n_jams``, ``n_onsets`` (the jams with a known onset: recorded data has none),
        ``shown_after_onset`` (the share of those shown by the onset plus each of
        ``after_s``, keyed by the seconds), ``shown_by_end`` (of every jam) and, for
        comparison, ``mounted_shown`` (the share of mounted attempts whose jam probability
        reaches ``level`` after their first contact: false alarms at that level).
    """
    s = traces.cal.shape[1]
    live = traces.ready & (np.arange(s)[None, :] <= traces.last[:, None])
    reached = np.maximum.accumulate(np.where(live, traces.cal[..., JAMMED], 0.0), axis=1) >= level

    def share(rows: np.ndarray, steps: np.ndarray) -> float | None:
        return float(reached[rows, steps].mean()) if len(rows) else None

    jams = np.flatnonzero(traces.labels == JAMMED)
    timed = jams[~np.isnan(traces.onset[jams])]
    mounted = np.flatnonzero(traces.labels == MOUNTED)
    shown = {}
    for delay in after_s:
        # the last step whose newest sample is at most onset + delay
        step = (traces.times[timed] <= (traces.onset[timed] + delay)[:, None]).sum(axis=1) - 1
        shown[f"{delay:g}"] = share(timed, np.clip(step, 0, traces.last[timed]))
    return {
        "level": level,
        "n_jams": int(len(jams)),
        "n_onsets": int(len(timed)),
        "shown_after_onset": shown,
        "shown_by_end": share(jams, traces.last[jams]),
        "mounted_shown": share(mounted, traces.last[mounted]),
    }
