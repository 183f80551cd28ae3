"""The study report's figures: mounted precision per run, one confusion matrix per run."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from classifiers.metrics import MOUNTED_PRECISION  # noqa: E402
from classifiers.report_runs import (  # noqa: E402
    INPUT_LABELS,
    MODEL_LABELS,
    TREATMENT_LABELS,
    Run,
    index_runs,
    run_axes,
    run_key,
)
from classifiers.report_tables import UNDEFINED_MARK, marked  # noqa: E402
from collar_gym.data.episode import CLASSES  # noqa: E402

#: The label of a bar whose run is not in the study (no bar is drawn there).
NOT_RUN = "not run"


def mounted_precision_figure(runs: list[Run]) -> Figure:
    """Bars of mounted precision (fold mean, std error bars) per model and treatment, one
    panel per input set, each bar labelled with the mean of Table 2 (and its
    :func:`~classifiers.report_tables.marked` mark), a run not in the study labelled
    :data:`NOT_RUN`, so that a 0 and a missing run differ; the legend sits beside the panel,
    clear of the bars."""
    inputs, models, treatments = run_axes(runs)
    index = index_runs(runs)
    fig, axes = plt.subplots(
        len(inputs),
        1,
        figsize=(max(6.0, 1.6 + 1.5 * len(models)), 3.4 * len(inputs)),
        squeeze=False,
    )
    width = 0.8 / len(treatments)
    for ax, inp in zip(axes[:, 0], inputs, strict=True):
        for j, t in enumerate(treatments):
            means, stds, labels = [], [], []
            for m in models:
                r = index.get((m, inp, t))
                vals = r["cv"][MOUNTED_PRECISION] if r else [np.nan]
                means.append(np.mean(vals))
                stds.append(np.std(vals) if r else 0.0)
                labels.append(
                    f"{means[-1]:.2f}" + marked(MOUNTED_PRECISION, r["cv"]["confusion"])
                    if r
                    else NOT_RUN
                )
            x = np.arange(len(models)) + (j - (len(treatments) - 1) / 2) * width
            ax.bar(x, means, width, yerr=stds, capsize=3, label=TREATMENT_LABELS.get(t, t))
            for xi, mean, std, label in zip(x, means, stds, labels, strict=True):
                # above the error bar, so that a wide spread does not hide it
                ax.text(xi, np.nan_to_num(mean) + std + 0.02, label, ha="center", va="bottom",
                        fontsize=7, rotation=90 if len(treatments) > 2 else 0)  # fmt: skip
        ax.set_xticks(np.arange(len(models)), [MODEL_LABELS.get(m, m) for m in models])
        ax.set_xlim(-0.5, len(models) - 0.5)  # a run not in the study keeps its place
        ax.set_ylim(0, 1.3)  # room for the labels above a bar of 1
        ax.set_yticks(np.linspace(0, 1, 6))
        ax.set_ylabel("mounted precision")
        ax.set_title(INPUT_LABELS.get(inp, inp))
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle(
        "Mounted precision of the chosen configurations (mean ± std over folds)", fontsize=10
    )
    if any(UNDEFINED_MARK in text.get_text() for ax in axes[:, 0] for text in ax.texts):
        fig.supxlabel(
            f"{UNDEFINED_MARK}k/n: undefined in k of the n folds (no mounted verdict), counted as 0",
            fontsize=8,
        )
    fig.tight_layout()
    return fig


def plot_mounted_precision(runs: list[Run], path: Path) -> Path:
    """Save :func:`mounted_precision_figure` as a PNG at ``path``."""
    fig = mounted_precision_figure(runs)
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
