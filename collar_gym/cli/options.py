"""Options and arguments that several ``collar-screw`` commands share: one definition each.

A command takes one as its parameter's type (``data: DataOption = None``) or, where only
the help text differs, calls the factory with its own text
(``out: Annotated[Path, out_option("PNG file to write.")] = Path("episodes.png")``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated, Any

import typer

from collar_gym.data.value_checks import SEED_MAX
from collar_gym.paths import DATA_ENV

#: The dataset folder a ``data`` command reads (None: its ``--data``, else as :data:`DataOption`).
DatasetArgument = Annotated[
    Path | None,
    typer.Argument(
        help=f"Dataset folder holding meta.csv and data/ (or --data). Default: ${DATA_ENV} if "
        "set, else the embedded simulated dataset.",
        show_default=False,
    ),
]


def chosen_folder(path: Path | None, data: Path | None) -> Path | None:
    """The folder a ``data`` command was given, as its argument or as ``--data`` (None: neither).

    :raises typer.BadParameter: when both are given and differ.
    """
    if path is not None and data is not None and path != data:
        raise typer.BadParameter(f"{path} and --data {data}: give the folder once")
    return path if path is not None else data


def check_folder_can_be_made(out: Path, option: str = "--out") -> None:
    """Refuse, touching nothing, an output that cannot be made or written: a file or a folder
    one may not write stands above it, or it is such a folder itself.

    A command calls it before its long work, which would otherwise end in an error.

    :param out: the output folder, or file (neither need exist).
    :param option: how the command names the folder, for the message.
    :raises FileExistsError: naming ``option``, ``out`` and what stands in the way.
    """
    above = next((p for p in out.absolute().parents if p.exists()), None)
    if above is not None and (not above.is_dir() or not os.access(above, os.W_OK | os.X_OK)):
        what = "a file" if not above.is_dir() else "not writable"
        raise FileExistsError(f"{option} {out}: {above} is {what}, so the folder cannot be made")
    if out.is_dir() and not os.access(out, os.W_OK | os.X_OK):
        raise FileExistsError(f"{option} {out} is not writable: expected a folder to write into")


#: ``--data``: the dataset a command works on (None: :func:`collar_gym.sources.resolve_dataset`).
DataOption = Annotated[
    Path | None,
    typer.Option(
        "--data",
        help=f"Dataset folder in the public layout. Default: ${DATA_ENV} if set, else the "
        "embedded simulated dataset.",
    ),
]


def epochs_option(default: str) -> Any:
    """``--epochs``: the classifier's most training epochs; ``default`` says what leaving it
    out gives (the option's value is then None)."""
    return typer.Option(
        "--epochs",
        min=1,
        help="The classifier's most training epochs (early stopping may stop sooner). "
        f"Default: {default}.",
        show_default=False,
    )


#: ``--sim-episodes``: a fresh simulated set evaluated beside the test split.
SimEpisodesOption = Annotated[
    int,
    typer.Option(
        "--sim-episodes",
        min=0,
        help="Also evaluate on this many freshly simulated episodes (0: none).",
    ),
]


def out_option(help: str) -> Any:
    """``--out``: where a command writes; ``help`` says what it writes there."""
    return typer.Option("--out", help=help)


def seed_option(help: str) -> Any:
    """``--seed``, an integer from 0 to :data:`~collar_gym.data.value_checks.SEED_MAX` (what
    numpy's, torch's and SB3's generators all take: one outside is refused as it is given,
    not deep in one of them); ``help`` says what the seed draws."""
    return typer.Option("--seed", min=0, max=SEED_MAX, help=help)


def classifier_option(help: str) -> Any:
    """``--classifier``: a classifier artifact folder; ``help`` says what the command needs it for."""
    return typer.Option("--classifier", help=help)
