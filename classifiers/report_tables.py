"""The study report's tables: the paper's Tables 2 and 3, costs and paired t-tests."""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Sequence

import numpy as np

from classifiers.metrics import JAMMED_RECALL, MOUNTED_PRECISION, undefined_metrics
from classifiers.report_runs import (
    INPUT_LABELS,
    MODEL_LABELS,
    PAPER_TABLE2,
    TREATMENT_LABELS,
    Run,
    index_runs,
    run_axes,
    run_key,
)
from classifiers.search import OBJECTIVES
from classifiers.stats import corrected_ttest, paired_ttest


def _mean_std(values: Sequence[float]) -> str:
    return f"{np.mean(values):.2f} ± {np.std(values):.2f}"


def format_params(n: int) -> str:
    """A parameter count the way the paper's Table 3 writes it (0.3 k, 94.4 k, 7.31 M)."""
    if n >= 1_000_000:
        return f"{n / 1e6:.3g} M"
    return f"{n / 1e3:.3g} k" if n >= 1000 else f"{n / 1e3:.1f} k"


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    """A Markdown table: the header, its rule and one line per row of cells."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


#: The mark of a figure settled as 0 where it is undefined (:func:`marked`).
UNDEFINED_MARK = "†"

#: What :data:`UNDEFINED_MARK` means, said under a table that holds one.
UNDEFINED_NOTE = (
    f'{UNDEFINED_MARK}k/n: undefined in k of the n folds (a zero division: no "mounted" '
    "verdict for Pr, no jammed episode for Re), counted as 0 there, the paper's reading; "
    f"{UNDEFINED_MARK} alone: so on the test part."
)


def marked(metric: str, confusions: Sequence[Sequence[Sequence[int]]]) -> str:
    """The mark of a figure whose metric is undefined in some of its batches: ``†k/n`` (or
    ``†`` for one batch), empty where it is defined in every one.

    :param metric: a metric of :func:`~classifiers.metrics.task_metrics`.
    :param confusions: the confusion matrix of each batch (fold) the figure averages.
    """
    k = sum(metric in undefined_metrics(c) for c in confusions)
    if not k:
        return ""
    return f" {UNDEFINED_MARK}" + (f"{k}/{len(confusions)}" if len(confusions) > 1 else "")


def table2(runs: list[Run], part: str = "cv") -> str:
    """Mounted precision and jammed recall per model x treatment, one block per input set,
    figures settled as 0 where undefined marked (:func:`marked`, :data:`UNDEFINED_NOTE`).

    :param part: ``cv`` (mean ± std over folds, the paper's Table 2) or ``test``.
    :raises ValueError: for another ``part``.
    """
    if part not in ("cv", "test"):
        raise ValueError(f"table2: part {part!r}: expected 'cv' or 'test'")
    inputs, models, treatments = run_axes(runs)
    index = index_runs(runs)
    header = ["Model"] + [
        f"{TREATMENT_LABELS.get(t, t)} {figure}" for t in treatments for figure in ("Pr", "Re")
    ]
    lines: list[str] = []
    for inp in inputs:
        rows = []
        for m in models:
            cells = [MODEL_LABELS.get(m, m)]
            for t in treatments:
                r = index.get((m, inp, t))
                if r is None:
                    cells += ["–", "–"]
                elif part == "cv":
                    cells += [
                        _mean_std(r["cv"][metric]) + marked(metric, r["cv"]["confusion"])
                        for metric in (MOUNTED_PRECISION, JAMMED_RECALL)
                    ]
                else:
                    cells += [
                        f"{r['test'][metric]:.2f}" + marked(metric, [r["test"]["confusion"]])
                        for metric in (MOUNTED_PRECISION, JAMMED_RECALL)
                    ]
            rows.append(cells)
        lines += [f"*{INPUT_LABELS.get(inp, inp)}*", "", markdown_table(header, rows), ""]
    if any(UNDEFINED_MARK in line for line in lines):
        lines += [UNDEFINED_NOTE, ""]
    return "\n".join(lines)


def paper_comparison(runs: list[Run]) -> str:
    """This study's fold means beside the paper's Table 2, for the runs the paper has."""
    header = ["Run", "Pr (this study)", "Pr (paper)", "Re (this study)", "Re (paper)"]
    rows = []
    for r in runs:
        paper = PAPER_TABLE2.get((r["model"], r["inputs"], r["treatment"]))
        if paper is None:
            continue
        rows.append(
            [run_key(r), f"{np.mean(r['cv'][MOUNTED_PRECISION]):.2f}", f"{paper[0]:.2f}",
             f"{np.mean(r['cv'][JAMMED_RECALL]):.2f}", f"{paper[1]:.2f}"]
        )  # fmt: skip
    return markdown_table(header, rows)


def table3(runs: list[Run]) -> str:
    """Parameter counts of the chosen configurations (the paper's Table 3)."""
    inputs, models, treatments = run_axes(runs)
    index = index_runs(runs)
    header = ["Model", "Inputs"] + [TREATMENT_LABELS.get(t, t) for t in treatments]
    rows = [
        [MODEL_LABELS.get(m, m), inp]
        + [
            format_params(index[(m, inp, t)]["n_params"]) if (m, inp, t) in index else "–"
            for t in treatments
        ]
        for m, inp in itertools.product(models, inputs)
    ]
    return markdown_table(header, rows)


def cost_table(runs: list[Run]) -> str:
    """Expected task cost, accuracy and balanced accuracy of every run, folds and test."""
    header = ["Run", "cost (folds)", "cost (test)", "balanced acc. (folds)", "accuracy (test)"]
    rows = [
        [run_key(r), _mean_std(r["cv"]["expected_cost"]), f"{r['test']['expected_cost']:.3f}",
         _mean_std(r["cv"]["balanced_accuracy"]), f"{r['test']['accuracy']:.2f}"]
        for r in runs
    ]  # fmt: skip
    return markdown_table(header, rows)


def top_candidates(runs: list[Run], objective: str, n: int = 3) -> list[Run]:
    """The ``n`` runs with the best fold mean of the objective's metric."""
    metric, direction = OBJECTIVES[objective]
    sign = -1.0 if direction == "maximize" else 1.0
    return sorted(runs, key=lambda r: sign * float(np.mean(r["cv"][metric])))[:n]


def fold_sizes(run: Run) -> tuple[int, int]:
    """Mean (training, validation) episodes per fold, from the fold confusion matrices."""
    n_val = [int(np.sum(c)) for c in run["cv"]["confusion"]]
    total = sum(n_val)  # k-fold partitions the training part
    return round(np.mean([total - v for v in n_val])), round(np.mean(n_val))


def ttest_metrics(objective: str) -> tuple[str, ...]:
    """The metrics the t-tests compare: the paper's two, then the objective's if it is another."""
    paper = (MOUNTED_PRECISION, JAMMED_RECALL)
    metric = OBJECTIVES[objective][0]
    return paper if metric in paper else (*paper, metric)


def ttest_table(
    candidates: list[Run], metrics: Sequence[str] = (MOUNTED_PRECISION, JAMMED_RECALL)
) -> str:
    """Plain and Nadeau–Bengio corrected paired t-tests between every pair of candidates.

    :param candidates: the runs compared (:func:`top_candidates`).
    :param metrics: the per-fold metrics compared (:func:`ttest_metrics`).
    """
    header = ["A", "B", "metric", "mean A − B", "p (paired t)", "p (corrected)"]
    rows = []
    for a, b in itertools.combinations(candidates, 2):
        n_train, n_test = fold_sizes(a)
        for metric in metrics:
            fa, fb = a["cv"][metric], b["cv"][metric]
            if len(fa) != len(fb) or len(fa) < 2:
                continue
            plain = paired_ttest(fa, fb)
            corr = corrected_ttest(fa, fb, n_train, n_test)
            rows.append(
                [run_key(a), run_key(b), metric, f"{plain.mean_difference:+.3f}", format_p(plain.p),
                 format_p(corr.p)]
            )  # fmt: skip
    return markdown_table(header, rows)


def format_p(p: float) -> str:
    """A p-value as the report writes it: 4 decimals, ``<0.001``, or why there is none."""
    if np.isnan(p):
        return "n/a (constant difference)"
    return "<0.001" if p < 0.001 else f"{p:.4f}"
