"""The ``collar-screw`` command: every package's commands in one app."""

from __future__ import annotations

from collar_gym.cli import app, run

# classifiers and agents add their commands to the same app (imports register them)
import classifiers.cli  # noqa: E402,F401  isort: skip


def main() -> None:
    """Entry point of the ``collar-screw`` console script."""
    run(app)


if __name__ == "__main__":
    main()
