"""The study's report: the paper's tables, paired tests and figures from the runs.

Everything here reads the runs in the form of ``results.json`` (see
:mod:`classifiers.study`), so a report can be rebuilt from that file alone.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from classifiers.metrics import JAMMED_RECALL, MOUNTED_PRECISION  # noqa: E402
from classifiers.search import OBJECTIVES  # noqa: E402
from classifiers.stats import corrected_ttest, paired_ttest  # noqa: E402
from collar_gym.data.episode import CLASSES  # noqa: E402

Run = dict[str, Any]

MODEL_LABELS = {
    "mlp": "MLP",
    "cnn": "CNN",
    "lstm": "LSTM",
    "transformer": "Transformer",
    "vit": "ViT",
}
TREATMENT_LABELS = {
    "original": "Original",
    "cw": "Original + CW",
    "balanced": "Balanced",
    "synthetic": "Synthetic",
}
INPUT_LABELS = {"ft": "F/T (without rotation)", "ft+rot": "F/T + rotation"}

#: The paper's Table 2 (10-fold means): (model, inputs, treatment) -> (mounted Pr, jammed Re).
PAPER_TABLE2: dict[tuple[str, str, str], tuple[float, float]] = {
    (m, i, t): v
    for (m, i), row in {
        ("mlp", "ft"): [(0.79, 0.00), (0.86, 0.81), (0.85, 0.00), (0.87, 0.00)],
        ("cnn", "ft"): [(0.87, 0.25), (0.74, 0.20), (0.90, 0.25), (0.89, 0.42)],
        ("lstm", "ft"): [(0.71, 0.00), (0.63, 0.37), (0.70, 0.17), (0.76, 0.08)],
        ("transformer", "ft"): [(0.75, 0.00), (0.40, 0.34), (0.87, 0.42), (0.86, 0.75)],
        ("vit", "ft"): [(0.95, 0.00), (0.79, 0.02), (0.87, 0.33), (0.83, 0.17)],
        ("mlp", "ft+rot"): [(0.79, 0.00), (0.81, 0.57), (0.85, 0.00), (0.87, 0.00)],
        ("cnn", "ft+rot"): [(0.82, 0.00), (0.83, 0.48), (0.88, 0.17), (0.88, 0.17)],
        ("lstm", "ft+rot"): [(0.64, 0.00), (0.61, 0.42), (0.73, 0.17), (0.84, 0.42)],
        ("transformer", "ft+rot"): [(0.85, 0.00), (0.44, 0.36), (0.83, 0.75), (0.87, 0.00)],
        ("vit", "ft+rot"): [(0.93, 0.00), (0.84, 0.01), (0.89, 0.92), (0.82, 0.25)],
    }.items()
    for t, v in zip(TREATMENT_LABELS, row, strict=True)
}

#: The baseline that, this good, makes the simulated task too easy a stand-in for the real one.
DIFFICULTY_BASELINE = ("cnn", "original", "ft")
TOO_EASY = {JAMMED_RECALL: 0.9, MOUNTED_PRECISION: 0.95}

BARS_PNG = "mounted_precision.png"
CONFUSION_DIR = "confusion"


def run_key(run: Run) -> str:
    return f"{run['model']}-{run['treatment']}-{run['inputs']}"


def _ordered(values: Sequence[str], order: Sequence[str]) -> list[str]:
    known = [v for v in order if v in values]
    return known + sorted(v for v in set(values) if v not in order)


def _mean_std(values: Sequence[float]) -> str:
    return f"{np.mean(values):.2f} ± {np.std(values):.2f}"


def format_params(n: int) -> str:
    """A parameter count the way the paper's Table 3 writes it (0.3 k, 94.4 k, 7.31 M)."""
    if n >= 1_000_000:
        return f"{n / 1e6:.3g} M"
    return f"{n / 1e3:.3g} k" if n >= 1000 else f"{n / 1e3:.1f} k"


def _axes(runs: list[Run]) -> tuple[list[str], list[str], list[str]]:
    return (
        _ordered([r["inputs"] for r in runs], list(INPUT_LABELS)),
        _ordered([r["model"] for r in runs], list(MODEL_LABELS)),
        _ordered([r["treatment"] for r in runs], list(TREATMENT_LABELS)),
    )


def _index(runs: list[Run]) -> dict[tuple[str, str, str], Run]:
    return {(r["model"], r["inputs"], r["treatment"]): r for r in runs}


def table2(runs: list[Run], part: str = "cv") -> str:
    """Mounted precision and jammed recall per model x treatment, one block per input set.

    :param part: ``cv`` (mean ± std over folds, the paper's Table 2) or ``test``.
    """
    inputs, models, treatments = _axes(runs)
    index = _index(runs)
    head = (
        "| Model | "
        + " | ".join(
            f"{TREATMENT_LABELS.get(t, t)} Pr | {TREATMENT_LABELS.get(t, t)} Re" for t in treatments
        )
        + " |"
    )
    rule = "|---|" + "---|---|" * len(treatments)
    lines: list[str] = []
    for inp in inputs:
        lines += [f"*{INPUT_LABELS.get(inp, inp)}*", "", head, rule]
        for m in models:
            cells = []
            for t in treatments:
                r = index.get((m, inp, t))
                if r is None:
                    cells += ["–", "–"]
                elif part == "cv":
                    cells += [
                        _mean_std(r["cv"][MOUNTED_PRECISION]),
                        _mean_std(r["cv"][JAMMED_RECALL]),
                    ]
                else:
                    cells += [
                        f"{r['test'][MOUNTED_PRECISION]:.2f}",
                        f"{r['test'][JAMMED_RECALL]:.2f}",
                    ]
            lines.append(f"| {MODEL_LABELS.get(m, m)} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def paper_comparison(runs: list[Run]) -> str:
    """This study's fold means beside the paper's Table 2, for the runs the paper has."""
    lines = [
        "| Run | Pr (this study) | Pr (paper) | Re (this study) | Re (paper) |",
        "|---|---|---|---|---|",
    ]
    for r in runs:
        paper = PAPER_TABLE2.get((r["model"], r["inputs"], r["treatment"]))
        if paper is None:
            continue
        lines.append(
            f"| {run_key(r)} | {np.mean(r['cv'][MOUNTED_PRECISION]):.2f} | {paper[0]:.2f} "
            f"| {np.mean(r['cv'][JAMMED_RECALL]):.2f} | {paper[1]:.2f} |"
        )
    return "\n".join(lines)


def table3(runs: list[Run]) -> str:
    """Parameter counts of the chosen configurations (the paper's Table 3)."""
    inputs, models, treatments = _axes(runs)
    index = _index(runs)
    lines = [
        "| Model | Inputs | " + " | ".join(TREATMENT_LABELS.get(t, t) for t in treatments) + " |",
        "|---|---|" + "---|" * len(treatments),
    ]
    for m, inp in itertools.product(models, inputs):
        cells = [
            format_params(index[(m, inp, t)]["n_params"]) if (m, inp, t) in index else "–"
            for t in treatments
        ]
        lines.append(f"| {MODEL_LABELS.get(m, m)} | {inp} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def cost_table(runs: list[Run]) -> str:
    """Expected task cost, accuracy and balanced accuracy of every run, folds and test."""
    lines = [
        "| Run | cost (folds) | cost (test) | balanced acc. (folds) | accuracy (test) |",
        "|---|---|---|---|---|",
    ]
    for r in runs:
        lines.append(
            f"| {run_key(r)} | {_mean_std(r['cv']['expected_cost'])} | {r['test']['expected_cost']:.3f} "
            f"| {_mean_std(r['cv']['balanced_accuracy'])} | {r['test']['accuracy']:.2f} |"
        )
    return "\n".join(lines)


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


def ttest_table(candidates: list[Run]) -> str:
    """Plain and Nadeau–Bengio corrected paired t-tests between every pair of candidates."""
    lines = [
        "| A | B | metric | mean A − B | p (paired t) | p (corrected) |",
        "|---|---|---|---|---|---|",
    ]
    for a, b in itertools.combinations(candidates, 2):
        n_train, n_test = fold_sizes(a)
        for metric in (MOUNTED_PRECISION, JAMMED_RECALL):
            fa, fb = a["cv"][metric], b["cv"][metric]
            if len(fa) != len(fb) or len(fa) < 2:
                continue
            plain = paired_ttest(fa, fb)
            corr = corrected_ttest(fa, fb, n_train, n_test)
            lines.append(
                f"| {run_key(a)} | {run_key(b)} | {metric} | {plain.mean_difference:+.3f} "
                f"| {_p(plain.p)} | {_p(corr.p)} |"
            )
    return "\n".join(lines)


def _p(p: float) -> str:
    if np.isnan(p):
        return "n/a (constant difference)"
    return "<0.001" if p < 0.001 else f"{p:.4f}"


def baseline_scores(runs: list[Run]) -> tuple[float, float] | None:
    """Fold means (mounted precision, jammed recall) of the CNN / original / ft run, if any."""
    model, treatment, inputs = DIFFICULTY_BASELINE
    base = _index(runs).get((model, inputs, treatment))
    if base is None:
        return None
    return float(np.mean(base["cv"][MOUNTED_PRECISION])), float(np.mean(base["cv"][JAMMED_RECALL]))


def too_easy(runs: list[Run]) -> bool | None:
    """Item 9: True when the baseline meets both thresholds of :data:`TOO_EASY`; None without it."""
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
    index = _index(runs)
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


def plot_mounted_precision(runs: list[Run], path: Path) -> Path:
    """Bar plot of mounted precision (fold mean, std error bars) per model and treatment."""
    inputs, models, treatments = _axes(runs)
    index = _index(runs)
    fig, axes = plt.subplots(
        len(inputs),
        1,
        figsize=(max(6.0, 1.6 + 1.5 * len(models)), 3.4 * len(inputs)),
        squeeze=False,
    )
    width = 0.8 / len(treatments)
    for ax, inp in zip(axes[:, 0], inputs, strict=True):
        for j, t in enumerate(treatments):
            means, stds = [], []
            for m in models:
                r = index.get((m, inp, t))
                vals = r["cv"][MOUNTED_PRECISION] if r else [np.nan]
                means.append(np.mean(vals))
                stds.append(np.std(vals) if r else 0.0)
            x = np.arange(len(models)) + (j - (len(treatments) - 1) / 2) * width
            ax.bar(x, means, width, yerr=stds, capsize=3, label=TREATMENT_LABELS.get(t, t))
        ax.set_xticks(np.arange(len(models)), [MODEL_LABELS.get(m, m) for m in models])
        ax.set_ylim(0, 1.05)
        ax.set_ylabel("mounted precision")
        ax.set_title(INPUT_LABELS.get(inp, inp))
        ax.legend(fontsize=8, ncol=len(treatments), loc="lower right")
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle(
        "Mounted precision of the chosen configurations (mean ± std over folds)", fontsize=10
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path


def plot_confusion(run: Run, path: Path) -> Path:
    """The test part's confusion matrix of one run (counts, rows true class)."""
    cm = np.asarray(run["test"]["confusion"])
    fig, ax = plt.subplots(figsize=(4, 3.6))
    ax.imshow(cm, cmap="Blues")
    labels = [c.replace("_", " ") for c in CLASSES]
    ax.set_xticks(range(len(CLASSES)), labels)
    ax.set_yticks(range(len(CLASSES)), labels)
    ax.set_xlabel("verdict")
    ax.set_ylabel("true outcome")
    for (i, j), n in np.ndenumerate(cm):
        ax.text(
            j, i, str(n), ha="center", va="center", color="white" if n > cm.max() / 2 else "black"
        )
    ax.set_title(f"{run_key(run)} (test)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path


def write_report(runs: list[Run], out: Path, meta: dict[str, Any]) -> Path:
    """Write ``report.md``, the bar plot and one confusion matrix per run into ``out``.

    :param runs: the runs, as in ``results.json``.
    :param out: the output folder.
    :param meta: the study's settings (profile, objective, folds, trials, data...), listed
        at the top; ``objective`` chooses the top candidates of the t-tests.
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
        ttest_table(candidates) if len(candidates) > 1 else "Only one run: nothing to compare.",
        "",
        "## Confusion matrices (test part)",
        "",
        "\n".join(f"- [{run_key(r)}]({CONFUSION_DIR}/{run_key(r)}.png)" for r in runs),
        "",
    ]
    path = out / "report.md"
    path.write_text("\n".join(sections), encoding="utf-8")
    return path
