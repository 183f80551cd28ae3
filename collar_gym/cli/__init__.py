"""The command line of collar_gym's layer: ``data`` and ``simulate`` commands."""

from collar_gym.cli import data, plot, simulate  # noqa: F401  (register their commands)
from collar_gym.cli.app import app, console, data_app, err_console, run

__all__ = ["app", "console", "data_app", "err_console", "run"]
