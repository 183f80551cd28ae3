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


def detection_figure(episodes: dict[str, Sequence[EpisodeResult]], title: str = ""):
    """Histograms of the decision times of right calls, one panel per true class; a policy of
    :data:`TIMED` that was played but called no episode of a class right stays in that
    panel's legend with ``n=0``, so it does not read as not evaluated.

    :param episodes: per-episode results by policy name.
    :param title: the figure's title (default "time to detection").
    """
    fig, axes = plt.subplots(1, len(CLASSES), figsize=(13, 3.6), sharey=True)
    longest = max((r.duration for rs in episodes.values() for r in rs), default=1.0)
    bins = np.linspace(0, longest, 31)
    for c, ax in enumerate(axes):
        for i, name in enumerate(TIMED):  # one colour per policy in every panel
            if name not in episodes:
                continue
            times = [r.decision_time for r in episodes[name] if r.label == c == r.verdict]
            label = f"{name} (n={len(times)})"
            if times:
                ax.hist(times, bins=bins, histtype="step", linewidth=1.6, color=f"C{i}",
                        label=label)  # fmt: skip
            else:
                ax.plot([], [], color=f"C{i}", linewidth=1.6, linestyle=":", label=label)
        ax.set_title(f"true {CLASSES[c]}, called right")
        ax.set_xlabel("decision time (s)")
        ax.set_xlim(0, longest)  # every panel on the recording's time axis, an empty one too
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    axes[0].set_ylabel("episodes")
    fig.suptitle(title or "time to detection")
    fig.tight_layout()
    return fig


def detection_histograms(
    episodes: dict[str, Sequence[EpisodeResult]], path: str | Path, title: str = ""
) -> Path:
    """:func:`detection_figure` as a PNG.

    :param episodes: per-episode results by policy name.
    :param path: the PNG to write.
    :param title: the figure's title.
    """
    fig = detection_figure(episodes, title)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def cost_earliness_figure(curve: Sequence[dict], points: dict[str, dict], title: str = ""):
    """Mean task cost against earliness: the threshold sweep and other policies' points.

    Policies often coincide (an agent that accepts everything sits on ``always_mounted``),
    so each legend entry carries its policy's cost and earliness, and thresholds of the
    sweep that land on one point share one label, instead of being drawn over each other.

    :param curve: :func:`agents.evaluation.sweep_thresholds`'s output.
    :param points: policy name -> its summary (``mean_cost``, ``earliness``, ``cost_ci95``).
    :param title: the figure's title (default "cost versus earliness").
    """
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    x = [p["earliness"] for p in curve]
    y = [p["mean_cost"] for p in curve]
    ax.plot(x, y, "o-", color="0.5", label="threshold sweep")
    labels: dict[tuple[float, float], list[str]] = {}
    for p in curve:
        labels.setdefault((p["earliness"], p["mean_cost"]), []).append(f"{p['threshold']:g}")
    for xy, thresholds in labels.items():
        text = ", ".join(thresholds) if len(thresholds) < 3 else f"{thresholds[0]}–{thresholds[-1]}"
        right = xy[0] > 0.8  # inside the axes, where a label at earliness 1 would run off
        ax.annotate(text, xy, fontsize=7, xytext=(-3 if right else 3, 3), textcoords="offset points",
                    ha="right" if right else "left")  # fmt: skip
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
            fmt=markers.get(name, "o"), markersize=10 if name == "rl" else 7, capsize=3,
            label=f"{name}: {s['mean_cost']:.3f} at {s['earliness']:.2f}",
        )  # fmt: skip
    ax.set_xlabel("earliness (fraction of the recording seen when deciding)")
    ax.set_ylabel("mean task cost (95 % CI)")
    ax.set_title(title or "cost versus earliness")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def cost_earliness(
    curve: Sequence[dict], points: dict[str, dict], path: str | Path, title: str = ""
) -> Path:
    """:func:`cost_earliness_figure` as a PNG.

    :param curve: :func:`agents.evaluation.sweep_thresholds`'s output.
    :param points: policy name -> its summary (``mean_cost``, ``earliness``, ``cost_ci95``).
    :param path: the PNG to write.
    :param title: the figure's title.
    """
    fig = cost_earliness_figure(curve, points, title)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
