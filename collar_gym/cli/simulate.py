"""``collar-screw simulate``: write simulated episodes in the public layout.

:func:`simulate` is the command; the root app adds it (:mod:`agents.cli`).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from collar_gym.cli.console import console
from collar_gym.cli.options import check_folder_can_be_made, out_option, seed_option


def simulate(
    out: Annotated[Path, out_option("Folder to write (meta.csv and data/).")],
    episodes: Annotated[int, typer.Option("--episodes", min=1, help="Number of episodes.")] = 479,
    seed: Annotated[int, seed_option("Dataset seed.")] = 0,
    workers: Annotated[
        int | None, typer.Option("--workers", min=1, help="Processes (default: all cores).")
    ] = None,
    alignment: Annotated[
        float | None,
        typer.Option("--alignment", min=0.0, help="Alignment phase duration in s (default 20)."),
    ] = None,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="Replace an existing dataset.")
    ] = False,
) -> None:
    """Simulate screwing attempts with MuJoCo; the result is the same for a seed on any core count."""
    from collar_gym.data import write_dataset
    from collar_gym.data.writer import check_writable_folder
    from collar_gym.simulation import SimParams, class_frequencies, simulate_dataset

    params = SimParams() if alignment is None else SimParams(alignment_duration=alignment)
    out = out.expanduser()
    # before minutes of simulation
    replacing = check_writable_folder(out, overwrite, "--overwrite")
    check_folder_can_be_made(out)
    if replacing:
        console.print(f"{out}: replacing the dataset there (--overwrite)", highlight=False)
    start = time.perf_counter()
    dataset = simulate_dataset(episodes, seed, workers=workers, progress=True, params=params)
    write_dataset(dataset, out, overwrite=overwrite)
    shares = class_frequencies(dataset.labels)
    console.print(
        f"wrote {len(dataset)} episodes to {out} in {time.perf_counter() - start:.1f} s: "
        + ", ".join(f"{k} {v:.1%}" for k, v in shares.items()),
        highlight=False,
    )
