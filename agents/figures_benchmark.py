"""The benchmark's figures (PNG): cost against earliness, detection-time CDFs per class."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from agents.scoring import score  # noqa: E402
from agents.stopping import THRESHOLDS, Formulation, Threshold, decide, decision_times  # noqa: E402
from agents.trace_arrays import TraceArrays  # noqa: E402
from collar_gym.data import CLASSES  # noqa: E402


def sweep(traces: TraceArrays, formulation: Formulation, inputs: str, k: int) -> list[dict]:
    """The threshold rule's (earliness, mean cost) for every threshold of the sweep."""
    rows = []
    for threshold in THRESHOLDS:
        steps, verdicts = decide(Threshold(formulation, threshold, k), traces)
        s, _ = score(traces, steps, verdicts, formulation)
        rows.append({"inputs": inputs, "threshold": threshold, "k": k,
                     "mean_cost": s["mean_cost"], "earliness": s["earliness"]})  # fmt: skip
    return rows


#: Line styles of :func:`style`: ten colours each, so 40 policies draw apart.
LINESTYLES: tuple[str, ...] = ("-", "--", ":", "-.")
#: Markers of :func:`style`, as :data:`LINESTYLES`.
MARKERS: str = "os^D"


def style(j: int) -> dict:
    """The colour, line style and marker of the ``j``-th policy of a figure: distinct for
    ``j`` below 40, the same policy drawn alike in every panel."""
    return {"color": f"C{j % 10}", "linestyle": LINESTYLES[j // 10 % 4],
            "marker": MARKERS[j // 10 % 4]}  # fmt: skip


def _legend_beside(fig, axes, order: list[str] | None = None) -> None:
    """One legend for the figure, right of its panels where it hides no data, with every
    policy drawn in any panel once (in ``order``, where given)."""
    found: dict = {}
    for ax in np.atleast_1d(axes):
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            found.setdefault(label, handle)
    rank = {name: i for i, name in enumerate(order or [])}
    labels = sorted(found, key=lambda name: rank.get(name, len(rank)))
    fig.legend([found[name] for name in labels], labels, fontsize=6, loc="center left",
               bbox_to_anchor=(1.0, 0.5))  # fmt: skip


def cost_earliness_figure(block: dict, title: str):
    """Mean cost (95 % CI) against earliness of every policy, with the threshold sweeps."""
    fig, ax = plt.subplots(figsize=(8, 5.5))
    for i, inputs in enumerate(sorted({r["inputs"] for r in block["sweep"]})):
        rows = [r for r in block["sweep"] if r["inputs"] == inputs]
        ax.plot([r["earliness"] for r in rows], [r["mean_cost"] for r in rows], "-", color=f"C{i}",
                alpha=0.4, label=f"threshold sweep [{inputs}]")  # fmt: skip
    for j, (name, s) in enumerate(block["policies"].items()):
        low, high = s["cost_ci95"]
        st = style(j)
        ax.errorbar(s["earliness"], s["mean_cost"], yerr=[[s["mean_cost"] - low], [high - s["mean_cost"]]],
                    fmt=st["marker"], capsize=3, label=name, color=st["color"])  # fmt: skip
    ax.set_xlabel("earliness (fraction of the first attempt seen when deciding)")
    ax.set_ylabel("mean cost per pin (95 % CI)")
    ax.set_yscale("log")
    ax.set_title(title)
    fig.tight_layout()
    _legend_beside(fig, ax)
    return fig


def cost_earliness(block: dict, path: str | Path, title: str) -> Path:
    """:func:`cost_earliness_figure` as a PNG."""
    return _save(cost_earliness_figure(block, title), path)


def detection_figure(decisions: dict[str, tuple], title: str):
    """Per true class, the CDF of the decision times of right verdicts, one line per policy
    (drawn alike in every panel, :func:`style`)."""
    fig, axes = plt.subplots(1, len(CLASSES), figsize=(14, 4), sharey=True)
    for c, ax in enumerate(axes):
        for j, (name, (traces, steps, verdicts)) in enumerate(decisions.items()):
            times = decision_times(traces, steps)
            right = (traces.labels == c) & (verdicts == c)
            n = int((traces.labels == c).sum())
            if not right.any() or n == 0:
                continue
            t = np.sort(times[right])
            st = style(j)
            ax.step(t, np.arange(1, len(t) + 1) / n, where="post", color=st["color"],
                    linestyle=st["linestyle"], label=name)  # fmt: skip
        ax.set_title(f"true {CLASSES[c]}: share called right by time t")
        ax.set_xlabel("decision time (s)")
    axes[0].set_ylabel("fraction of the class")
    fig.suptitle(title)
    fig.tight_layout()
    _legend_beside(fig, axes, list(decisions))
    return fig


def detection_cdfs(decisions: dict[str, tuple], path: str | Path, title: str) -> Path:
    """:func:`detection_figure` as a PNG."""
    return _save(detection_figure(decisions, title), path)


def _save(fig, path: str | Path) -> Path:
    fig.savefig(path, dpi=110, bbox_inches="tight")  # the legend beside the panels included
    plt.close(fig)
    return Path(path)
