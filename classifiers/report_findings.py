"""The study report's findings: is the task too easy, which runs collapse, does balancing help."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from classifiers.metrics import JAMMED_RECALL, MOUNTED_PRECISION
from classifiers.report_runs import MODEL_LABELS, Run, index_runs, run_key
from classifiers.report_tables import fold_sizes, format_p
from classifiers.stats import corrected_ttest
from collar_gym.data.episode import CLASSES

#: The baseline that, this good, makes the simulated task too easy a stand-in for the real one.
DIFFICULTY_BASELINE = ("cnn", "original", "ft")
TOO_EASY = {JAMMED_RECALL: 0.9, MOUNTED_PRECISION: 0.95}


def baseline_scores(runs: list[Run]) -> tuple[float, float] | None:
    """Fold means (mounted precision, jammed recall) of the CNN / original / ft run, if any."""
    model, treatment, inputs = DIFFICULTY_BASELINE
    base = index_runs(runs).get((model, inputs, treatment))
    if base is None:
        return None
    return float(np.mean(base["cv"][MOUNTED_PRECISION])), float(np.mean(base["cv"][JAMMED_RECALL]))


def too_easy(runs: list[Run]) -> bool | None:
    """The difficulty check: True when the baseline meets both thresholds of :data:`TOO_EASY`.

    None when the study has no baseline run (:data:`DIFFICULTY_BASELINE`).
    """
    scores = baseline_scores(runs)
    if scores is None:
        return None
    return not _below_thresholds(scores)


def _below_thresholds(scores: tuple[float, float]) -> list[str]:
    """The metrics of :data:`TOO_EASY` that ``scores`` (as :func:`baseline_scores`) stay under."""
    metrics = (MOUNTED_PRECISION, JAMMED_RECALL)
    return [m for m, x in zip(metrics, scores, strict=True) if x < TOO_EASY[m]]


def difficulty(runs: list[Run]) -> str:
    """The report's sentence on the difficulty check."""
    scores = baseline_scores(runs)
    if scores is None:
        return "Not judged: the baseline CNN / original / ft is not in this study."
    below = [m.replace("_", " ") for m in _below_thresholds(scores)]
    verdict = (
        "**simulated task too easy**: the baseline reaches both thresholds, so the data is not a fair stand-in"
        if not below
        else f"not too easy: the baseline stays below the {' and the '.join(below)} threshold"
        + ("s" if len(below) == 2 else "")
    )
    return (
        f"Baseline CNN / original / ft over the folds: mounted precision {scores[0]:.2f} "
        f"(threshold {TOO_EASY[MOUNTED_PRECISION]}), jammed recall {scores[1]:.2f} "
        f"(threshold {TOO_EASY[JAMMED_RECALL]}): {verdict}."
    )


def predicted_classes(confusion: Sequence[Sequence[int]]) -> list[str]:
    """The classes a model predicted at least once, from a confusion matrix (rows true)."""
    columns = np.asarray(confusion).sum(axis=0)
    return [c for c, n in zip(CLASSES, columns, strict=True) if n > 0]


def collapsed(runs: list[Run]) -> str:
    """The report's lines on runs that predict a single class (folds and test part)."""
    lines = []
    for r in runs:
        folds = [predicted_classes(c) for c in r["cv"]["confusion"]]
        single = [f[0] for f in folds if len(f) == 1]
        test = predicted_classes(r["test"]["confusion"])
        if single or len(test) == 1:
            where = []
            if single:
                where.append(f"in {len(single)} of {len(folds)} folds")
            if len(test) == 1:
                where.append(
                    "on the test part" + ("" if single else f" (in none of the {len(folds)} folds)")
                )
            names = ", ".join(sorted(set(single + (test if len(test) == 1 else []))))
            lines.append(f"- {run_key(r)}: predicts a single class ({names}) {' and '.join(where)}")
    return (
        "\n".join(lines)
        if lines
        else "No run predicts a single class in any fold or on the test part."
    )


#: The corrected paired t-test's p under which :func:`balancing_effect` calls a change more
#: than the folds' noise.
SIGNIFICANCE = 0.05


def balancing_effect(runs: list[Run]) -> str:
    """How often SMOTE balancing raises cross-validated jammed recall over the original data,
    each raise given with its fold-mean difference and Nadeau–Bengio corrected paired
    t-test p (both runs are scored on the same folds), and how many of them are beyond the
    folds' noise (p < :data:`SIGNIFICANCE`, or the same raise in every fold)."""
    index = index_runs(runs)
    pairs = [(m, i) for (m, i, t) in index if t == "original" and (m, i, "balanced") in index]
    if not pairs:
        return "Not judged: the study has no original/balanced pair."
    raised = []
    for m, i in pairs:
        balanced, original = index[(m, i, "balanced")], index[(m, i, "original")]
        fb, fo = balanced["cv"][JAMMED_RECALL], original["cv"][JAMMED_RECALL]
        if np.mean(fb) > np.mean(fo):
            p = corrected_ttest(fb, fo, *fold_sizes(original)).p
            raised.append((f"{MODEL_LABELS.get(m, m)} / {i}", float(np.mean(fb) - np.mean(fo)), p))
    # a shift the same in every fold has no variance (p nan): no fold's noise to be within
    significant = sum(np.isnan(p) or p < SIGNIFICANCE for _, _, p in raised)
    details = "; ".join(
        f"{name} {diff:+.2f}, "
        + ("the same in every fold" if np.isnan(p) else f"corrected p {format_p(p)}")
        for name, diff, p in raised
    )
    return (
        f"SMOTE balancing raises the cross-validated jammed recall over the original data for "
        f"{len(raised)} of {len(pairs)} model/input pairs"
        + (
            f" ({details}): {significant} of them beyond the folds' noise "
            f"(corrected paired t-test p < {SIGNIFICANCE}, or the same in every fold)"
            if raised
            else ""
        )
        + "."
    )
