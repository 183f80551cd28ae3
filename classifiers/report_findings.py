"""The study report's findings: is the task too easy, which runs collapse, does balancing help."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from classifiers.metrics import JAMMED_RECALL, MOUNTED_PRECISION
from classifiers.report_runs import MODEL_LABELS, Run, index_runs, run_key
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
    return scores[0] >= TOO_EASY[MOUNTED_PRECISION] and scores[1] >= TOO_EASY[JAMMED_RECALL]


def difficulty(runs: list[Run]) -> str:
    """The report's sentence on the difficulty check."""
    scores = baseline_scores(runs)
    if scores is None:
        return "Not judged: the baseline CNN / original / ft is not in this study."
    verdict = (
        "**simulated task too easy**: the baseline reaches both thresholds, so the data is not a fair stand-in"
        if too_easy(runs)
        else "not too easy: the baseline stays below the thresholds"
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
            where = f"{len(single)} of {len(folds)} folds" + (
                " and on the test part" if len(test) == 1 else ""
            )
            names = ", ".join(sorted(set(single + (test if len(test) == 1 else []))))
            lines.append(f"- {run_key(r)}: predicts a single class ({names}) in {where}")
    return "\n".join(lines) if lines else "No run predicts a single class in any fold."


def balancing_effect(runs: list[Run]) -> str:
    """How often SMOTE balancing raises cross-validated jammed recall over the original data."""
    index = index_runs(runs)
    pairs = [(m, i) for (m, i, t) in index if t == "original" and (m, i, "balanced") in index]
    if not pairs:
        return "Not judged: the study has no original/balanced pair."
    raised = [
        (m, i) for m, i in pairs
        if np.mean(index[(m, i, "balanced")]["cv"][JAMMED_RECALL])
        > np.mean(index[(m, i, "original")]["cv"][JAMMED_RECALL])
    ]  # fmt: skip
    return (
        f"SMOTE balancing raises the cross-validated jammed recall over the original data for "
        f"{len(raised)} of {len(pairs)} model/input pairs"
        + (f" ({', '.join(MODEL_LABELS.get(m, m) for m, _ in raised)})" if raised else "")
        + "."
    )
