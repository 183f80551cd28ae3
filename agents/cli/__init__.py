"""The ``collar-screw`` command: the root app, every package's commands added here.

Each package's command modules only define their commands and groups; this module is the
one place that puts them together (the console script ``collar-screw`` and
``python -m agents.cli`` run :func:`main`):

- ``data describe|validate|plot`` and ``simulate``: :mod:`collar_gym.cli`;
- ``study``: :mod:`classifiers.cli`;
- ``agents train-rl|evaluate``, ``demo`` and ``benchmark``: :mod:`agents.cli.commands`.

Options several commands share are defined once, in :mod:`collar_gym.cli.options`.
"""

from __future__ import annotations

import typer

from agents.cli.commands import agents_app, benchmark_command, demo_command
from classifiers.cli import study_command
from collar_gym.cli import data_app, run, simulate

app = typer.Typer(
    name="collar-screw",
    help="Collar screwing: data, simulation, environment, classifiers and agents.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
app.command("simulate")(simulate)
app.command("study")(study_command)
app.command("demo")(demo_command)
app.command("benchmark")(benchmark_command)
app.add_typer(data_app, name="data")
app.add_typer(agents_app, name="agents")


def main() -> None:
    """Entry point of the ``collar-screw`` console script."""
    run(app)


__all__ = ["app", "main"]
