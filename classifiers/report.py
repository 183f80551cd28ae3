"""The study's report: the paper's tables, paired tests and figures from the runs.

Everything here reads the runs in the form of ``results.json`` (see
:mod:`classifiers.study`), so a report can be rebuilt from that file and the study's
settings (``meta`` of :func:`write_report`, listed at the top of ``report.md``: its
``objective`` picks the runs the t-tests compare and adds its metric to them).
:func:`write_report` puts together the tables (:mod:`classifiers.report_tables`), the
findings (:mod:`classifiers.report_findings`) and the figures
(:mod:`classifiers.report_figures`); runs are named and labelled by
:mod:`classifiers.report_runs`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from classifiers.report_figures import plot_confusion, plot_mounted_precision
from classifiers.report_findings import balancing_effect, collapsed, difficulty
from classifiers.report_runs import Run, run_key
from classifiers.report_tables import (
    cost_table,
    fold_sizes,
    paper_comparison,
    table2,
    table3,
    top_candidates,
    ttest_metrics,
    ttest_table,
)

BARS_PNG = "mounted_precision.png"
CONFUSION_DIR = "confusion"


def write_report(runs: list[Run], out: Path, meta: dict[str, Any]) -> Path:
    """Write ``report.md``, the bar plot and one confusion matrix per run into ``out``.

    :param runs: the runs, as in ``results.json``.
    :param out: the output folder.
    :param meta: the study's settings (profile, objective, folds, trials, data...), listed
        at the top; ``objective`` chooses the top candidates of the t-tests, which compare
        its metric too (:func:`~classifiers.report_tables.ttest_metrics`).
    :return: the path of ``report.md``.
    """
    if not runs:
        raise ValueError("no runs to report")
    out = Path(out)
    (out / CONFUSION_DIR).mkdir(parents=True, exist_ok=True)
    plot_mounted_precision(runs, out / BARS_PNG)
    for r in runs:
        plot_confusion(r, out / CONFUSION_DIR / f"{run_key(r)}.png")
    objective = meta.get("objective", "mounted_precision")
    candidates = top_candidates(runs, objective)
    n_train, n_test = fold_sizes(runs[0])
    sections = [
        "# Collar screwing study",
        "",
        "\n".join(f"- {k}: {v}" for k, v in meta.items()),
        "",
        "## Mounted precision (Pr) and jammed recall (Re), cross-validation (Table 2 analogue)",
        "",
        "Mean ± std over the folds of each run's chosen configuration (the best trial of its study).",
        "",
        table2(runs, "cv"),
        f"![mounted precision]({BARS_PNG})",
        "",
        "## The same on the test part",
        "",
        "The chosen configuration retrained on the whole training part, scored once on the test part.",
        "",
        table2(runs, "test"),
        "## Beside the paper's Table 2",
        "",
        paper_comparison(runs),
        "",
        "## Difficulty of the task",
        "",
        difficulty(runs),
        "",
        balancing_effect(runs),
        "",
        "## Runs that predict a single class",
        "",
        collapsed(runs),
        "",
        "## Parameter counts of the chosen configurations (Table 3 analogue)",
        "",
        table3(runs),
        "",
        "## Task cost and accuracy",
        "",
        cost_table(runs),
        "",
        f"## Paired t-tests between the top {len(candidates)} runs by {objective}",
        "",
        "The plain paired t-test over the folds (the paper's) and the Nadeau–Bengio corrected "
        f"resampled t-test (variance × (1/k + n_test/n_train), here n_train ≈ {n_train}, "
        f"n_test ≈ {n_test}), which accounts for the folds sharing training data.",
        "",
        ttest_table(candidates, ttest_metrics(objective))
        if len(candidates) > 1
        else "Only one run: nothing to compare.",
        "",
        "## Confusion matrices (test part)",
        "",
        "\n".join(f"- [{run_key(r)}]({CONFUSION_DIR}/{run_key(r)}.png)" for r in runs),
        "",
    ]
    path = out / "report.md"
    path.write_text("\n".join(sections), encoding="utf-8")
    return path
