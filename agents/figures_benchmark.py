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


def cost_earliness(block: dict, path: str | Path, title: str) -> Path:
    """Mean cost (95 % CI) against earliness of every policy, with the threshold sweeps."""
    fig, ax = plt.subplots(figsize=(8, 5.5))
    for i, inputs in enumerate(sorted({r["inputs"] for r in block["sweep"]})):
        rows = [r for r in block["sweep"] if r["inputs"] == inputs]
        ax.plot([r["earliness"] for r in rows], [r["mean_cost"] for r in rows], "-", color=f"C{i}",
                alpha=0.4, label=f"threshold sweep [{inputs}]")  # fmt: skip
    for j, (name, s) in enumerate(block["policies"].items()):
        low, high = s["cost_ci95"]
        ax.errorbar(s["earliness"], s["mean_cost"], yerr=[[s["mean_cost"] - low], [high - s["mean_cost"]]],
                    fmt="os^D"[j // 10 % 4], capsize=3, label=name, color=f"C{j % 10}")  # fmt: skip
    ax.set_xlabel("earliness (fraction of the first attempt seen when deciding)")
    ax.set_ylabel("mean cost per pin (95 % CI)")
    ax.set_yscale("log")
    ax.set_title(title)
    ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def detection_cdfs(decisions: dict[str, tuple], path: str | Path, title: str) -> Path:
    """Per true class, the CDF of the decision times of right verdicts, one line per policy."""
    fig, axes = plt.subplots(1, len(CLASSES), figsize=(14, 4), sharey=True)
    for c, ax in enumerate(axes):
        for j, (name, (traces, steps, verdicts)) in enumerate(decisions.items()):
            times = decision_times(traces, steps)
            right = (traces.labels == c) & (verdicts == c)
            n = int((traces.labels == c).sum())
            if not right.any() or n == 0:
                continue
            t = np.sort(times[right])
            ax.step(t, np.arange(1, len(t) + 1) / n, where="post", color=f"C{j % 10}",
                    linestyle="-" if j < 10 else "--", label=name)  # fmt: skip
        ax.set_title(f"true {CLASSES[c]}: share called right by time t")
        ax.set_xlabel("decision time (s)")
    axes[0].set_ylabel("fraction of the class")
    axes[-1].legend(fontsize=6)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
