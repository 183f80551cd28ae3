"""The study report's figures: mounted precision per run, one confusion matrix per run."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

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
from collar_gym.data.episode import CLASSES  # noqa: E402


def plot_mounted_precision(runs: list[Run], path: Path) -> Path:
    """Bar plot of mounted precision (fold mean, std error bars) per model and treatment."""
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
