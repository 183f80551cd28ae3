"""``python -m agents.cli``: the ``collar-screw`` command."""

from agents.cli import main

main()
