"""A classifier's belief about the outcome, from the stream seen so far.

A :class:`Scorer` turns a growing stream into class probabilities: ``reset()`` at the
start of an episode, then ``update(rows)`` with the new raw rows returns the
probabilities (3,) given everything seen so far. ``classifiers.online.OnlineScorer``
is one; anything with these two methods is another.

:class:`Belief` feeds one scorer per environment and caches what it returns by the
stream's running hash: the same prefix of the same episode is scored once, however
many policies, threshold sweeps or RL epochs look at it. It also applies the
calibration fitted by :mod:`agents.calibration`. Once the recording has ended,
:meth:`Belief.final` gives the scorer's verdict on the complete recording where the scorer
has one (``end()``: :class:`classifiers.streaming.StreamingScorer`'s end head).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np

from agents.common.stream import StreamState
from collar_gym.costs import TaskCosts


class Scorer(Protocol):
    """Incremental class probabilities of a stream (see the module docstring)."""

    def reset(self) -> None: ...

    def update(self, rows: np.ndarray) -> np.ndarray: ...


def apply_temperature(
    proba: np.ndarray, temperature: float, bias: np.ndarray | None = None
) -> np.ndarray:
    """Temperature-scaled probabilities: softmax(log p / T + b), along the last axis.

    :param proba: (..., K) probabilities.
    :param temperature: T > 0; T > 1 softens, T < 1 sharpens, T = 1 is the identity.
    :param bias: optional (K,) per-class logit offsets (bias-corrected temperature scaling).
    """
    logits = np.log(np.clip(np.asarray(proba, dtype=np.float64), 1e-12, 1.0)) / temperature
    if bias is not None:
        logits = logits + np.asarray(bias, dtype=np.float64)
    logits -= logits.max(axis=-1, keepdims=True)
    e = np.exp(logits)
    return e / e.sum(axis=-1, keepdims=True)


def bayes_verdict(proba: np.ndarray, costs: TaskCosts) -> tuple[np.ndarray, np.ndarray]:
    """The verdict of least expected cost and that cost, for (..., 3) probabilities."""
    expected = np.asarray(proba) @ costs.matrix
    return expected.argmin(axis=-1), expected.min(axis=-1)


class Belief:
    """Calibrated class probabilities of the stream kept in a :class:`StreamState`.

    :param scorer_factory: makes a fresh :class:`Scorer` (one per environment).
    :param temperature: the calibration temperature applied to the scorer's output.
    :param bias: the calibration's per-class logit offsets (None: none).
    """

    def __init__(
        self,
        scorer_factory: Callable[[], Scorer],
        temperature: float = 1.0,
        bias: np.ndarray | None = None,
    ) -> None:
        self.scorer_factory = scorer_factory
        #: The stream's columns the scorer reads, in order, where its factory says (else None).
        self.channels: tuple[str, ...] | None = getattr(scorer_factory, "channels", None)
        self.temperature = float(temperature)
        self.bias = None if bias is None else np.asarray(bias, dtype=np.float64)
        self._cache: dict[bytes, tuple[np.ndarray, bool]] = {}
        self._ends: dict[bytes, tuple[np.ndarray | None]] = {}  # final(), by the same key

    def check_channels(self, channels: Sequence[str]) -> None:
        """Refuse a stream whose columns are not those the scorer reads, in its order.

        :param channels: the environment's channels, in observation order.
        :raises ValueError: naming both orders (a reordered stream gives wrong beliefs).
        """
        if self.channels is not None and tuple(channels) != self.channels:
            raise ValueError(
                f"the belief reads the channels {list(self.channels)} in that order; the "
                f"environment observes {list(channels)}: build the scorer with the "
                "environment's channels (agents.experiment.scorer_factory(artifact, channels))"
            )

    def raw(self, state: StreamState) -> np.ndarray:
        """The scorer's probabilities (uncalibrated) of the stream in ``state``.

        Only a cache miss runs the scorer, fed with the rows it has not seen yet, so a
        policy may call this at every step or only at the last one.

        :param state: the environment's stream state, updated with this step's rows.
        """
        return self._score(state)[0]

    def ready(self, state: StreamState) -> bool:
        """Whether the belief rests on evidence: the scorer's ``ready`` (True if it has none).

        :class:`classifiers.online.OnlineScorer` returns the training priors until the first
        contact and a complete segment; a verdict on those would rest on nothing seen.
        """
        return self._score(state)[1]

    def _score(self, state: StreamState) -> tuple[np.ndarray, bool]:
        hit = self._cache.get(state.digest)
        if hit is not None:
            return hit
        scorer, proba = self._fed(state)
        self._cache[state.digest] = hit = (proba, bool(getattr(scorer, "ready", True)))
        return hit

    def _fed(self, state: StreamState) -> tuple[Scorer, np.ndarray]:
        """The state's scorer, fed the rows it has not seen yet, and what it returned."""
        memory = state.memory
        scorer = memory.get("scorer")
        if scorer is None:
            scorer = memory["scorer"] = self.scorer_factory()
            scorer.reset()
            memory["fed"] = 0
        stream = state.stream()
        proba = np.asarray(scorer.update(stream[memory["fed"] :]), dtype=np.float64).reshape(-1)
        memory["fed"] = len(stream)
        return scorer, proba

    def final(self, state: StreamState, raw: bool = False) -> np.ndarray:
        """The belief (3,) on the stream in ``state`` as a complete recording: the scorer's
        ``end()`` verdict where it gives one (the end head's own probabilities, which the
        calibration does not touch), else the calibrated belief (``raw``: the scorer's)."""
        proba = self.raw(state) if raw else self(state)
        hit = self._ends.get(state.digest)
        if hit is None:
            scorer = state.memory.get("scorer")
            if scorer is None or state.memory["fed"] != len(state.stream()):  # a cache hit
                scorer = self._fed(state)[0]
            end = getattr(scorer, "end", None)
            self._ends[state.digest] = hit = (None if end is None else end(),)
        return proba if hit[0] is None else np.asarray(hit[0], dtype=np.float64).reshape(-1)

    def __call__(self, state: StreamState) -> np.ndarray:
        """Calibrated probabilities (3,) of the stream so far."""
        return self.calibrate(self.raw(state))

    def calibrate(self, proba: np.ndarray) -> np.ndarray:
        """The calibration applied to (..., 3) scorer probabilities."""
        return apply_temperature(proba, self.temperature, self.bias)
