"""Truncation or padding of a series to a fixed number of time steps."""

from __future__ import annotations

from typing import Literal

import numpy as np

Pad = Literal["edge", "zero"]


def fix_length(x: np.ndarray, length: int, pad: Pad = "edge") -> np.ndarray:
    """A series cut or padded at its end to exactly ``length`` time steps.

    Longer series keep their first ``length`` steps (the start of the task, aligned at
    first contact, is what every episode shares). Shorter ones are padded at the end:
    ``"edge"`` (the default) repeats the last sample, the state the robot was left in,
    so padding adds no artificial step to the signals; ``"zero"`` appends zeros.

    :param x: array of shape (T,) or (T, C), time along axis 0.
    :param length: the number of time steps wanted, at least 1.
    :param pad: ``"edge"`` or ``"zero"``.
    :return: a new array of shape (length,) or (length, C), same dtype as ``x``.
    :raises ValueError: for a bad length or pad mode, or an empty series with ``"edge"``.
    """
    if length < 1:
        raise ValueError(f"length must be at least 1, got {length}")
    if pad not in ("edge", "zero"):
        raise ValueError(f"unknown pad mode {pad!r}: expected 'edge' or 'zero'")
    x = np.asarray(x)
    if x.ndim not in (1, 2):
        raise ValueError(f"expected a series of shape (T,) or (T, C), got {x.shape}")
    n = x.shape[0]
    if n >= length:
        return x[:length].copy()
    if n == 0 and pad == "edge":
        raise ValueError("cannot edge-pad an empty series: it has no last value")
    tail_shape = (length - n,) + x.shape[1:]
    tail = (
        np.zeros(tail_shape, dtype=x.dtype) if pad == "zero" else np.broadcast_to(x[-1], tail_shape)
    )
    return np.concatenate([x, tail], axis=0)
