"""The actions of ``CollarScrew-v0`` and ``CollarScrewLine-v0``: wait, or commit to a verdict.

Action 0 waits; action ``c + 1`` commits class index ``c`` of
:data:`~collar_gym.data.CLASSES` (1 mounted, 2 not mounted, 3 jammed). The environments,
the agents' policies and their tests all convert through :func:`verdict_action` and
:func:`action_verdict`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from collar_gym.data import CLASSES

#: Action meanings, in action order.
ACTIONS: tuple[str, ...] = ("wait",) + CLASSES
N_ACTIONS = len(ACTIONS)
#: The "keep watching" action.
WAIT = 0


def verdict_action(verdict: int | np.ndarray) -> int | np.ndarray:
    """The action committing class index ``verdict`` (0 mounted, 1 not mounted, 2 jammed).

    An integer array is converted element by element (a vector env's verdicts).
    """
    return verdict + 1 if isinstance(verdict, np.ndarray) else int(verdict) + 1


def action_verdict(action: int) -> int:
    """The class index a verdict action (1, 2 or 3) commits."""
    return action - 1


def action_index(action: Any) -> int:
    """The action as a Python int in [0, 4), or a clear error.

    :raises ValueError: for anything but an integer (or a 0-d integer array) in range.
    """
    if isinstance(action, (int, np.integer)) or (
        isinstance(action, np.ndarray) and action.shape == () and action.dtype.kind in "iu"
    ):
        index = int(action)
        if 0 <= index < N_ACTIONS:
            return index
    raise ValueError(
        f"invalid action {action!r}: expected an integer in [0, {N_ACTIONS}): "
        + ", ".join(f"{i} {name}" for i, name in enumerate(ACTIONS))
    )
