"""The evaluation's figures (PNG, matplotlib's Agg backend)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from agents.evaluation import EpisodeResult  # noqa: E402
from collar_gym.data import CLASSES  # noqa: E402

#: Policies drawn in the detection-time histograms (those that decide at varying times).
TIMED = ("threshold", "cost_aware", "rl", "full_length")


def detection_histograms(
    episodes: dict[str, Sequence[EpisodeResult]], path: str | Path, title: str = ""
) -> Path:
    """Histograms of the decision times of right calls, one panel per true class.

    :param episodes: per-episode results by policy name.
    :param path: the PNG to write.
    """
    fig, axes = plt.subplots(1, len(CLASSES), figsize=(13, 3.6), sharey=True)
    longest = max((r.duration for rs in episodes.values() for r in rs), default=1.0)
    bins = np.linspace(0, longest, 31)
    for c, ax in enumerate(axes):
        for i, name in enumerate(TIMED):  # one colour per policy in every panel
            times = [r.decision_time for r in episodes.get(name, []) if r.label == c == r.verdict]
            if times:
                ax.hist(
                    times,
                    bins=bins,
                    histtype="step",
                    linewidth=1.6,
                    color=f"C{i}",
                    label=f"{name} (n={len(times)})",
                )
        ax.set_title(f"true {CLASSES[c]}, called right")
        ax.set_xlabel("decision time (s)")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    axes[0].set_ylabel("episodes")
    fig.suptitle(title or "time to detection")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def cost_earliness(
    curve: Sequence[dict], points: dict[str, dict], path: str | Path, title: str = ""
) -> Path:
    """Mean task cost against earliness: the threshold sweep and other policies' points.

    :param curve: :func:`agents.evaluation.sweep_thresholds`'s output.
    :param points: policy name -> its summary (``mean_cost``, ``earliness``, ``cost_ci95``).
    :param path: the PNG to write.
    """
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    x = [p["earliness"] for p in curve]
    y = [p["mean_cost"] for p in curve]
    ax.plot(x, y, "o-", color="0.5", label="threshold sweep")
    for p in curve:
        ax.annotate(
            f"{p['threshold']:g}",
            (p["earliness"], p["mean_cost"]),
            fontsize=7,
            xytext=(3, 3),
            textcoords="offset points",
        )
    markers = {
        "rl": "*",
        "full_length": "s",
        "full_length_bayes": "X",
        "cost_aware": "D",
        "threshold": "^",
        "always_mounted": "v",
        "oracle": "P",
    }
    for name, s in points.items():
        low, high = s["cost_ci95"]
        ax.errorbar(
            s["earliness"], s["mean_cost"], yerr=[[s["mean_cost"] - low], [high - s["mean_cost"]]],
            fmt=markers.get(name, "o"), markersize=10 if name == "rl" else 7, capsize=3, label=name,
        )  # fmt: skip
    ax.set_xlabel("earliness (fraction of the recording seen when deciding)")
    ax.set_ylabel("mean task cost (95 % CI)")
    ax.set_title(title or "cost versus earliness")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
