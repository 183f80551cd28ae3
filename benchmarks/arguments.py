"""Argument types shared by the benchmark scripts (imported from beside them)."""

from __future__ import annotations

import argparse
from collections.abc import Callable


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
