"""The command line of collar_gym's layer: the ``data`` group and the ``simulate`` command.

Nothing here registers itself anywhere: :mod:`agents.cli` builds the ``collar-screw`` root
and adds :data:`data_app` and :func:`simulate` to it. Options several commands share:
:mod:`collar_gym.cli.options`.
"""

from collar_gym.cli.console import DEBUG_ENV, console, err_console, run
from collar_gym.cli.data import data_app
from collar_gym.cli.simulate import simulate

__all__ = ["DEBUG_ENV", "console", "data_app", "err_console", "run", "simulate"]
