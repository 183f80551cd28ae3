"""Argument handling and goal verdicts shared by the benchmark scripts (imported from beside
them)."""

from __future__ import annotations

import argparse
import operator
from collections.abc import Callable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from collar_gym.data import Dataset


class _DefaultsShown(argparse.ArgumentDefaultsHelpFormatter):
    """Appends ``(default: ...)`` to every option's help but those defaulting to None, whose
    help says in words what they fall back on."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default is None:
            return action.help
        return super()._get_help_string(action)


def parser_for(doc: str) -> argparse.ArgumentParser:
    """A script's parser: its docstring's first paragraph as the description, and every
    option's default shown in ``--help``."""
    return argparse.ArgumentParser(
        description=" ".join(doc.split("\n\n")[0].split()), formatter_class=_DefaultsShown
    )


def at_least(minimum: int) -> Callable[[str], int]:
    """An ``argparse`` type: an integer of at least ``minimum``, else argparse's one-line error."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{value}: expected {minimum} or more")
        return value

    return parse


def number_at_least(minimum: float) -> Callable[[str], float]:
    """An ``argparse`` type: a finite number of at least ``minimum``, else argparse's error."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not value >= minimum or value == float("inf"):
            raise argparse.ArgumentTypeError(
                f"{value}: expected a finite number of {minimum} or more"
            )
        return value

    return parse


def load_data(parser: argparse.ArgumentParser, name: str, path: str | None) -> Dataset:
    """:func:`~collar_gym.sources.resolve_dataset` of ``path``, or the parser's one-line error
    naming the argument ``name`` when it cannot be loaded (a missing or broken folder)."""
    # imported when called: the scripts that load no dataset need not import its code
    from collar_gym.data import DataError
    from collar_gym.sources import resolve_dataset

    try:
        return resolve_dataset(path)
    except (DataError, OSError) as error:
        parser.error(f"{name}: {error}")


#: How a goal bounds its figure: the comparisons :func:`goal` accepts.
RELATIONS: dict[str, Callable[[float, float], bool]] = {
    "<": operator.lt,
    "<=": operator.le,
    ">=": operator.ge,
}


def verdict(value: float, relation: str, bound: float) -> str:
    """``"met"`` when ``value relation bound`` holds, else ``"MISSED"`` (also for NaN).

    :param value: the measured figure.
    :param relation: one of :data:`RELATIONS`.
    :param bound: the goal's bound.
    """
    return "met" if RELATIONS[relation](value, bound) else "MISSED"


def goal(figure: str, value: float, relation: str, bound: float, unit: str = "") -> str:
    """The line a script prints for a goal: the figure measured, the goal and its verdict.

    :param figure: what was measured, in words.
    :param value: the measured figure.
    :param relation: one of :data:`RELATIONS`.
    :param bound: the goal's bound.
    :param unit: printed after the value and the bound (``"x"``, ``" s"``).
    """
    shown = f"{value:.0f}" if abs(value) >= 100 else f"{value:.3g}"  # no exponents
    return (
        f"goal: {figure} {relation} {bound:g}{unit}; measured {shown}{unit}: "
        f"{verdict(value, relation, bound)}"
    )
