"""A rule whose only early verdict is "jammed": every other one waits for the end.

Past a jam's onset every second screwed damages the pin, where a failing mount only costs
the seconds it runs; and at the recording's end the belief is the end head's verdict on the
complete recording (:mod:`classifiers.streaming`), the surest there is. :class:`JamsFirst`
wraps a fitted rule: before the last step it commits only the rule's "jammed" verdicts and
waits instead of any other; at the last step it commits what the rule commits there. Chosen
on 500 held-out simulated pins (seed 777, never a test set; ``docs/benchmark-notes.md``):
with the end head, the early "not mounted" and "mounted" verdicts of ``cost_aware`` and
``lsmc`` cost more than waiting for the end did.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agents.stopping.rule import WAIT, Rule
from collar_gym.costs import JAMMED


@dataclass
class JamsFirst(Rule):
    """``rule``, committing early only the verdicts in ``early`` (see the module docstring).

    :param rule: the fitted rule it wraps (its state is its own: it sees every step).
    :param early: the class indices it may commit before the recording's last step.
    :param name: the row's name (default: the rule's, with ``_jams``).
    """

    rule: Rule
    early: tuple[int, ...] = (JAMMED,)
    name: str = ""

    def __post_init__(self) -> None:
        self.name = self.name or f"{self.rule.name}_jams"

    def reset(self, n: int) -> None:
        self.rule.reset(n)

    def clear(self, rows: np.ndarray) -> None:
        self.rule.clear(rows)

    def step(self, k, raw, cal, t, ready, at_end):
        out = self.rule.step(k, raw, cal, t, ready, at_end)
        held = ~at_end & (out != WAIT) & ~np.isin(out, self.early)
        return np.where(held, WAIT, out)
