"""The ``collar-screw`` command's root app and its error handling.

Commands register on :data:`app` (or its groups) from the modules that own them;
:func:`agents.cli.main` assembles every package's commands into one command.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable

import typer
from rich.console import Console
from rich.markup import escape

from collar_gym.data.errors import DataError

app = typer.Typer(
    name="collar-screw",
    help="Collar screwing: data, simulation, environment, classifiers and agents.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
data_app = typer.Typer(
    help="Inspect, validate and plot datasets in the public layout.", no_args_is_help=True
)
app.add_typer(data_app, name="data")

console = Console()
err_console = Console(stderr=True)

#: Set to 1 to see the full traceback of a user-facing error.
DEBUG_ENV = "COLLAR_GYM_DEBUG"


def run(typer_app: typer.Typer | Callable[[], object]) -> None:
    """Run a typer app, turning bad-input errors into one clear line and exit code 2."""
    try:
        typer_app()
    except (DataError, ValueError, FileNotFoundError, FileExistsError) as error:
        if os.environ.get(DEBUG_ENV) == "1":
            raise
        err_console.print(
            f"[bold red]error:[/] {escape(str(error))}", highlight=False, soft_wrap=True
        )
        sys.exit(2)
