"""Where the ``collar-screw`` commands print, and :func:`run`, which runs the command.

:func:`run` turns a bad-input error into one clear line on stderr and exit code 2 (set
``$COLLAR_GYM_DEBUG`` to 1 for the full traceback). The root app is built in
:mod:`agents.cli`, the package that owns the console script.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable

import typer
from rich.console import Console
from rich.markup import escape

from collar_gym.data.errors import DataError

console = Console()
err_console = Console(stderr=True)

#: Set to 1 to see the full traceback of a user-facing error.
DEBUG_ENV = "COLLAR_GYM_DEBUG"


def print_error(message: str, prefix: str = "error: ") -> None:
    """Print one error line on stderr (``message`` shown as it is, not read as markup).

    :param message: what is wrong and what was expected.
    :param prefix: what starts the line (``error: ``).
    """
    err_console.print(
        f"[bold red]{escape(prefix)}[/]{escape(message)}", highlight=False, soft_wrap=True
    )


#: The errors a bad input raises: each is said in one line, never as a traceback. A file
#: given where a folder is expected (or the reverse) and a folder one may not write are bad
#: paths, as a missing one is.
BAD_INPUT = (
    DataError, ValueError, FileNotFoundError, FileExistsError, NotADirectoryError,
    IsADirectoryError, PermissionError,
)  # fmt: skip


def run(typer_app: typer.Typer | Callable[[], object]) -> None:
    """Run a typer app, turning bad-input errors into one clear line and exit code 2.

    :param typer_app: the app (or any callable) to run.
    """
    try:
        typer_app()
    except BAD_INPUT as error:
        if os.environ.get(DEBUG_ENV) == "1":
            raise
        print_error(str(error))
        sys.exit(2)
    except ChildProcessError as error:  # a worker process died: no bad input, but no bug here
        if os.environ.get(DEBUG_ENV) == "1":
            raise
        print_error(str(error))
        sys.exit(1)
