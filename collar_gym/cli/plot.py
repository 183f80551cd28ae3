"""``collar-screw data plot``: example episodes of each class, phases and events marked.

:func:`plot` is the command (in :data:`collar_gym.cli.data.data_app`), :func:`plot_examples`
the figure.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from collar_gym.cli.console import console
from collar_gym.cli.options import (
    DataOption,
    DatasetArgument,
    check_folder_can_be_made,
    chosen_folder,
    out_option,
    seed_option,
)
from collar_gym.data import CLASSES, EVENTS, PHASES, Dataset

_PHASE_COLOURS = {"alignment": "#e8eef7", "backspin": "#fdf1dc", "screwing": "#e6f4e6"}
_EVENT_STYLES = {
    "first_contact": ("tab:green", "--"),
    "thread_engagement": ("tab:blue", "-."),
    "jam_onset": ("tab:red", ":"),
}


def plot_examples(dataset: Dataset, out: Path, per_class: int = 2, seed: int = 0) -> Path:
    """Draw ``per_class`` random episodes of each class: axial force, torque and rotation.

    Phase spans are shaded (when the episodes carry phases) and event times drawn as lines.

    :param dataset: the episodes (all 18 channels, or at least fz, mz and rotz).
    :param out: the PNG file to write.
    :param per_class: examples per class (columns).
    :param seed: picks the examples.
    :return: the file written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rng = np.random.default_rng(seed)
    labels = dataset.labels
    fig, axes = plt.subplots(
        len(CLASSES), per_class, figsize=(6.5 * per_class, 3.2 * len(CLASSES)), squeeze=False
    )
    drawn: set[str] = set()  # the events and phases marked somewhere, for the legend
    for row in range(len(CLASSES)):
        members = np.flatnonzero(labels == row)
        chosen = rng.choice(members, size=min(per_class, len(members)), replace=False)
        for col in range(per_class):
            ax = axes[row, col]
            if col >= len(chosen):
                ax.set_axis_off()
                continue
            drawn |= _draw(ax, dataset[int(chosen[col])])
    handles = [
        plt.Line2D([], [], color=c, linestyle=s, label=e.replace("_", " "))
        for e, (c, s) in _EVENT_STYLES.items()
        if e in drawn
    ] + [
        plt.Rectangle((0, 0), 1, 1, color=c, label=p)
        for p, c in _PHASE_COLOURS.items()
        if p in drawn
    ]
    if handles:
        fig.legend(handles=handles, loc="lower center", ncol=6, fontsize="small", frameon=False)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110, format="png")  # to this very name, whatever its suffix
    plt.close(fig)
    return out


def _draw(ax, episode) -> set[str]:
    """Draw one episode; return the phases and events it marks."""
    t = episode.time
    marked = set()
    if episode.phases is not None:
        for code, phase in enumerate(PHASES):
            inside = np.flatnonzero(episode.phases == code)
            if inside.size:
                ax.axvspan(t[inside[0]], t[inside[-1]], color=_PHASE_COLOURS[phase], zorder=0)
                marked.add(phase)
    ax.plot(t, episode.channel("fz"), color="tab:purple", linewidth=0.7, label="fz (N)")
    ax.set_ylabel("fz (N)", color="tab:purple", fontsize="small")
    twin = ax.twinx()
    twin.plot(t, episode.channel("mz"), color="tab:orange", linewidth=0.7)
    twin.set_ylabel("mz (N·m)", color="tab:orange", fontsize="small")
    rot = ax.twinx()
    rot.spines["right"].set_position(("axes", 1.13))
    rot.plot(t, episode.channel("rotz"), color="0.35", linewidth=0.8)
    rot.set_ylabel("rotz (deg)", color="0.35", fontsize="small")
    for event in EVENTS:
        if event in episode.events:
            colour, style = _EVENT_STYLES[event]
            ax.axvline(episode.events[event], color=colour, linestyle=style, linewidth=1.2)
            marked.add(event)
    ax.set_title(f"{episode.id}: {episode.outcome.value}", fontsize="small")
    ax.set_xlabel("time (s)", fontsize="small")
    ax.set_xlim(t[0], t[-1])
    return marked


def plot(
    path: DatasetArgument = None,
    data: DataOption = None,
    out: Annotated[Path, out_option("PNG file to write.")] = Path("episodes.png"),
    per_class: Annotated[int, typer.Option("--per-class", min=1, help="Examples per class.")] = 2,
    seed: Annotated[int, seed_option("Picks the examples.")] = 0,
) -> None:
    """Draw example episodes of each class with phase boundaries and event times (PNG)."""
    from collar_gym.sources import resolve_dataset

    if out.is_dir():
        raise FileExistsError(f"--out {out} is a folder: expected the PNG file to write")
    check_folder_can_be_made(out)  # its folder, before the data loads
    replaced = out.exists()
    written = plot_examples(resolve_dataset(chosen_folder(path, data)), out, per_class, seed)
    console.print(
        f"wrote {written}" + (" (replacing the file there)" if replaced else ""), highlight=False
    )
