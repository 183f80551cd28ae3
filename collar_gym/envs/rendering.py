"""The replay source's frame: a figure of the signals seen so far, as an RGB array."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from collar_gym.data import UNITS, Episode


def signals_frame(
    episode: Episode,
    channels: Sequence[str],
    seen: int,
    verdict: str | None = None,
    size: tuple[int, int] = (640, 480),
) -> np.ndarray:
    """Draw the first ``seen`` samples of ``channels``, one panel per unit, decision marked.

    :param episode: the episode being replayed.
    :param channels: the channels to draw.
    :param seen: how many samples the agent has seen.
    :param verdict: the verdict once decided (a vertical line at the last sample seen).
    :param size: (width, height) of the frame in pixels.
    :return: uint8 array of shape (height, width, 3).
    """
    dpi = 100
    fig = Figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    units = list(dict.fromkeys(UNITS[c] for c in channels))
    axes = fig.subplots(len(units), 1, sharex=True, squeeze=False)[:, 0]
    t = episode.time[:seen]
    for ax, unit in zip(axes, units, strict=True):
        for name in channels:
            if UNITS[name] == unit:
                ax.plot(t, episode.channel(name)[:seen], linewidth=0.8, label=name)
        ax.set_ylabel(unit)
        ax.legend(loc="upper left", fontsize="x-small", ncol=3)
        if verdict is not None:
            ax.axvline(t[-1], color="black", linestyle="--")
    axes[-1].set_xlim(episode.time[0], episode.time[-1])
    axes[-1].set_xlabel("time (s)")
    title = f"{episode.id}  t = {t[-1]:.2f} s"
    if verdict is not None:
        title += f"  verdict: {verdict} (true: {episode.outcome.value})"
    axes[0].set_title(title, fontsize="small")
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()
