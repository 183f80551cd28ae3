"""The evaluation's Markdown report, and its conclusion computed from the results."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from agents.evaluation import mean_ci
from agents.report_benchmark import UNDEFINED_NOTE, undefined
from classifiers.report_tables import UNDEFINED_MARK
from collar_gym.costs import DEFAULT_COSTS, TaskCosts
from collar_gym.data import CLASSES, SAMPLE_PERIOD

#: The policies that may decide before the end of the recording.
EARLY: tuple[str, ...] = ("threshold", "cost_aware", "rl")
#: "Well before the end of screwing": jams decided with at most this fraction of the recording seen.
WELL_BEFORE = 0.75

COLUMNS = (
    (
        "mean cost [95 % CI]",
        lambda s: f"{s['mean_cost']:.3f} [{s['cost_ci95'][0]:.3f}, {s['cost_ci95'][1]:.3f}]",
    ),
    ("mounted precision", lambda s: _metric(s, "mounted_precision")),
    ("jammed recall", lambda s: _metric(s, "jammed_recall")),
    ("not-mounted recall", lambda s: _metric(s, "recall_not_mounted")),
    ("mounted recall", lambda s: _metric(s, "recall_mounted")),
    ("earliness", lambda s: f"{s['earliness']:.3f}"),
    ("jam earliness", lambda s: _num(s["earliness_jammed"])),
    ("HM(acc, 1-earl.)", lambda s: f"{s['harmonic_mean']:.3f}"),
    ("abort rate", lambda s: f"{s['abort_rate']:.3f}"),
    ("jam detection median / p90 (s)", lambda s: _spread(s["detection_time"]["jammed"])),
    ("delay after onset median (s)", lambda s: _num(s["jam_onset_delay"]["median"])),
)


def _metric(s: dict, key: str) -> str:
    """A summary's metric, marked where it is a zero division settled as 0 (the mounted
    precision of a policy that never says "mounted"), so it does not read as a measured 0."""
    return f"{s[key]:.3f}" + (f" {UNDEFINED_MARK}" if key in undefined(s) else "")


def _num(v) -> str:
    return "–" if v is None else f"{v:.2f}"


def _spread(d: dict) -> str:
    return "–" if not d["n"] else f"{d['median']:.1f} / {d['p90']:.1f}"


def policy_table(summaries: dict[str, dict]) -> str:
    """A Markdown table, one row per policy, and :data:`~agents.report_benchmark.UNDEFINED_NOTE`
    under it where a figure of it is marked undefined."""
    lines = [
        "| policy | " + " | ".join(c for c, _ in COLUMNS) + " |",
        "|---" * (len(COLUMNS) + 1) + "|",
    ]
    for name, s in summaries.items():
        lines.append(f"| {name} | " + " | ".join(f(s) for _, f in COLUMNS) + " |")
    if any(undefined(s) for s in summaries.values()):
        lines += ["", UNDEFINED_NOTE]
    return "\n".join(lines)


def conclusion(summaries: dict[str, dict], episodes: dict[str, list[dict]] | None = None) -> dict:
    """Does an early policy beat ``full_length``: lower mean cost at equal or better mounted
    precision and jammed recall, deciding on jams well before the end?

    :param summaries: policy summaries of one evaluation set.
    :param episodes: per-episode results by policy, for the paired cost difference and
        ``one_verdict``.
    :return: ``achieved`` (some early policy meets every criterion and does not give every
        episode one verdict) and, per early policy, each criterion, the paired difference and
        ``one_verdict``: the class it gave every episode (a policy collapsed onto one
        verdict), else None.
    """
    base = summaries["full_length"]
    rows = {}
    for name in EARLY:
        s = summaries.get(name)
        if s is None:
            continue
        row = {
            "lower_cost": s["mean_cost"] < base["mean_cost"],
            "precision_ok": s["mounted_precision"] >= base["mounted_precision"],
            "recall_ok": s["jammed_recall"] >= base["jammed_recall"],
            "jams_early": s["earliness_jammed"] is not None
            and s["earliness_jammed"] <= WELL_BEFORE,
        }
        if episodes and name in episodes:
            diff = np.array(
                [
                    a["cost"] - b["cost"]
                    for a, b in zip(episodes[name], episodes["full_length"], strict=True)
                ]
            )
            mean, low, high = mean_ci(diff)
            row["paired_cost_difference"] = [mean, low, high]
            verdicts = {e["verdict"] for e in episodes[name]}
            row["one_verdict"] = CLASSES[verdicts.pop()] if len(verdicts) == 1 else None
        # a policy that gives every episode one verdict decides on nothing it sees
        row["all"] = not row.get("one_verdict") and all(
            row[k] for k in ("lower_cost", "precision_ok", "recall_ok", "jams_early")
        )
        rows[name] = row
    return {"achieved": any(r["all"] for r in rows.values()), "policies": rows}


def _conclusion_text(name: str, c: dict, summaries: dict[str, dict]) -> list[str]:
    base = summaries["full_length"]
    lines = [
        f"**{name} set**: "
        + (
            "an early-decision policy meets every criterion."
            if c["achieved"]
            else "no early-decision policy meets every criterion."
        )
    ]
    for policy, row in c["policies"].items():
        s = summaries[policy]
        marks = {
            k: "yes" if row[k] else "no"
            for k in ("lower_cost", "precision_ok", "recall_ok", "jams_early")
        }
        text = (
            f"- {policy}: mean cost {s['mean_cost']:.3f} vs {base['mean_cost']:.3f} (lower: {marks['lower_cost']}); "
            f"mounted precision {s['mounted_precision']:.3f} vs {base['mounted_precision']:.3f} (≥: {marks['precision_ok']}); "
            f"jammed recall {s['jammed_recall']:.3f} vs {base['jammed_recall']:.3f} (≥: {marks['recall_ok']}); "
            f"jams decided at {_num(s['earliness_jammed'])} of the recording (≤ {WELL_BEFORE}: {marks['jams_early']})"
        )
        if "paired_cost_difference" in row:
            m, lo, hi = row["paired_cost_difference"]
            text += (
                f"; paired cost difference to full_length {m:+.3f} [95 % CI {lo:+.3f}, {hi:+.3f}]"
            )
        if row.get("one_verdict"):
            text += f"; **one verdict for every episode** ({row['one_verdict']}): collapsed"
        lines.append(text)
    # an early policy the run did not play (``agents evaluate`` without ``--rl``) is said, not dropped
    lines += [
        f"- {policy}: not evaluated in this run" for policy in EARLY if policy not in c["policies"]
    ]
    return lines


def conclusions(results: dict) -> dict[str, dict]:
    """:func:`conclusion` of every evaluation set of :func:`agents.experiment.evaluate`'s results."""
    episodes = results.get("episodes", {})
    return {
        name: conclusion(block["policies"], episodes.get(name))
        for name, block in results["sets"].items()
    }


def write_report(
    results: dict,
    path: str | Path,
    sections: Sequence[str] = (),
    costs: TaskCosts = DEFAULT_COSTS,
    lead: Sequence[str] = (),
) -> Path:
    """Write ``report.md`` from :func:`agents.experiment.evaluate`'s results (left as they are).

    :param results: the results, their ``"conclusion"`` included (:func:`conclusions`).
    :param path: the report's path.
    :param sections: Markdown texts appended as they are (e.g. the demo's classifier candidates).
    :param costs: the costs the results were charged with (the report states them).
    :param lead: Markdown texts placed as they are after the run's facts, before the
        single-attempt tables (the demo's pin level, the default formulation).
    :return: ``path``.
    """
    if "conclusion" not in results:
        raise ValueError(
            "results without a 'conclusion': set results['conclusion'] = conclusions(results) first"
        )
    meta = results.get("meta", {})
    cal = results["calibration"]
    ch = results["choices"]
    lines = ["# Early decisions on collar screwing: policies compared", ""]
    if meta:
        lines += ["## Run", ""] + [f"- {k}: {v}" for k, v in meta.items()] + [""]
    lines += [text.strip("\n") + "\n" for text in lead]
    lines += [
        "## Fitted on validation (a part of the training split)",
        "",
        f"- calibration ({cal['method']}): temperature {cal['temperature']:.3f}, class logit offsets "
        f"{[round(b, 3) for b in cal['bias']]}; expected calibration error {cal['ece_before']:.3f} "
        f"before, {cal['ece_after']:.3f} after ({cal['ece_temperature_only']:.3f} with the temperature "
        f"alone); NLL {cal['nll_before']:.3f} -> {cal['nll_after']:.3f} ({cal['n_points']} validation steps)",
        f"- threshold policy: threshold {ch['threshold']}, k = {ch['k']} consecutive steps "
        f"(of {len(ch['search'])} pairs tried, least validation mean cost)",
        f"- every policy decides every {ch['stride']} samples ({ch['stride'] * SAMPLE_PERIOD:.2f} s)",
        "",
    ]
    for name, block in results["sets"].items():
        lines += [
            f"## {name.capitalize()} set ({block['n_episodes']} episodes)",
            "",
            policy_table(block["policies"]),
            "",
            f"![cost versus earliness](cost_vs_earliness_{name}.png)",
            f"![time to detection](detection_times_{name}.png)",
            "",
        ]
    lines += ["## Conclusion (computed from the results above)", ""]
    for name, c in results["conclusion"].items():
        lines += _conclusion_text(name, c, results["sets"][name]["policies"]) + [""]
    lines += [
        f"Costs are the environment's: the cost matrix's entry for the verdict, plus "
        f"{costs.time_cost:g} per second waited and {costs.damage_cost:g} per second screwed "
        "after a jam's onset (known for simulated jams only). "
        "Each 95 % CI is Student's t interval of a mean over the set's episodes: of the "
        "policy's costs, or for the paired difference of its cost minus `full_length`'s on "
        "each episode. "
        "Earliness is the fraction of the recording seen when deciding; detection times are over "
        "right calls only. These are single-attempt costs: an abort ends the matter, so aborting "
        "every attempt can look cheap; `collar-screw benchmark` also prices each pin, where an "
        "abort is followed by a fresh attempt (`CollarScrewLine-v0`).",
        "",
    ]
    Path(path).write_text("\n".join(lines) + "".join(sections))
    return Path(path)
