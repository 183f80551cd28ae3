"""Rebuild the raw signal stream from the environment's normalised windows.

``CollarScrew-v0`` shows an agent the last ``window`` samples, normalised with the
training split's statistics and zero-padded before the first sample. A classifier
wants the raw stream seen so far, in its own pre-processing, so each agent keeps the
stream in its state: at every step it inverts the normalisation of the rows that are
new since the previous step (the elapsed time tells how many) and appends them.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class StreamSpec:
    """How an environment's observations map back to raw samples.

    :param mean: (C,) per-channel mean the environment subtracted.
    :param std: (C,) per-channel scale the environment divided by.
    :param period: seconds between two samples.
    :param channels: the names of the C channels, in observation order.
    """

    mean: np.ndarray
    std: np.ndarray
    period: float
    channels: tuple[str, ...]

    @classmethod
    def from_env(cls, env) -> StreamSpec:
        """Read the normalisation of a ``CollarScrew-v0`` environment (wrapped or not).

        :param env: the environment, a wrapper around it, or a vectorised environment.
        """
        from agents.common.env_access import env_attribute

        return cls(
            mean=np.asarray(env_attribute(env, "mean"), dtype=np.float64),
            std=np.asarray(env_attribute(env, "std"), dtype=np.float64),
            period=float(env_attribute(env, "period")),
            channels=tuple(env_attribute(env, "channels")),
        )

    def samples_seen(self, elapsed: float) -> int:
        """Number of samples shown so far when the newest one is at ``elapsed`` seconds."""
        return int(round(float(elapsed) / self.period)) + 1


@dataclass
class StreamState:
    """One environment's stream so far, and whatever an agent keeps beside it.

    :param n_seen: number of samples seen so far.
    :param digest: a running hash of the stream, the key of cached beliefs.
    :param memory: the owning agent's per-episode memory (scorer state, counters...).
    """

    n_seen: int = 0
    digest: bytes = b""
    memory: dict = field(default_factory=dict)
    # the raw samples, rows [0, n_seen) in use; grown by doubling, so a step's rows cost
    # O(1) amortised and stream() is a view, where concatenating copied the whole stream
    _buffer: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), np.float32), repr=False)

    def update(self, spec: StreamSpec, signals: np.ndarray, elapsed: float) -> np.ndarray:
        """Append the rows of a window that are new since the last call; return them.

        :param spec: the environment's normalisation.
        :param signals: the (window, C) normalised window, newest row last.
        :param elapsed: seconds of the newest sample.
        :raises ValueError: when more samples are new than the window shows (stride > window,
            or a state that was not passed back).
        """
        n_now = spec.samples_seen(elapsed)
        new = n_now - self.n_seen
        if new < 0:
            raise ValueError(
                f"elapsed time went back ({n_now} < {self.n_seen} samples): "
                "pass episode_start=True at the start of each episode"
            )
        if new > len(signals) and self.n_seen == 0:
            raise ValueError(
                f"a fresh stream state at {elapsed:.3f} s, past the {len(signals)}-sample window: "
                "pass back the state predict returned (action, state = policy.predict(obs, state, "
                "episode_start)); the policy keeps the stream seen so far in it"
            )
        if new > len(signals):
            raise ValueError(
                f"{new} new samples but the window shows {len(signals)}: "
                "the environment's stride must not exceed its window"
            )
        block = np.asarray(signals[len(signals) - new :], dtype=np.float64) * spec.std + spec.mean
        block = block.astype(np.float32)
        if new:
            if n_now > len(self._buffer):
                grown = np.empty(
                    (max(n_now, 2 * len(self._buffer), 256), block.shape[1]), np.float32
                )
                if self.n_seen:
                    grown[: self.n_seen] = self._buffer[: self.n_seen]
                self._buffer = grown
            self._buffer[self.n_seen : n_now] = block
            self.n_seen = n_now
            self.digest = hashlib.blake2b(self.digest + block.tobytes(), digest_size=16).digest()
        return block

    def stream(self) -> np.ndarray:
        """The raw stream so far, shape (n_seen, C) ((0, 0) before any sample): a read-only
        view, which later updates leave as it is."""
        view = self._buffer[: self.n_seen]
        view.flags.writeable = False
        return view
