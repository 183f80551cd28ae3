"""The causal features of a raw stream: per-block statistics and a filter bank over them.

A stream is cut into blocks of :data:`BLOCK` samples (0.3 s, the agents' decision step);
each complete block gives, per channel, its mean, its standard deviation and its mean
minus the first block's (:func:`block_features`). :class:`FilterBank` summarises the
history of those features causally, O(1) work per block; :func:`filter_bank` runs it over
whole streams at once. The streaming belief model (:mod:`classifiers.streaming`) and the
batched agents (:mod:`agents.batched`) read the same arithmetic.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

#: Samples per model step: 25 x 12 ms = 0.3 s.
BLOCK = 25
#: Features per channel and block: mean, standard deviation, mean minus the first block's.
FEATURES_PER_CHANNEL = 3


def block_features(signals: np.ndarray, block: int = BLOCK) -> np.ndarray:
    """Causal features (n_blocks, 3 C) of the complete blocks of a (T, C) stream.

    Block ``k`` uses samples ``[k * block, (k + 1) * block)`` only (and block 0's mean).
    """
    signals = np.asarray(signals, dtype=np.float64)
    n = len(signals) // block
    c = signals.shape[1]
    if n == 0:
        return np.zeros((0, FEATURES_PER_CHANNEL * c))
    blocks = signals[: n * block].reshape(n, block, c)
    mean = blocks.mean(axis=1)
    std = np.sqrt(np.maximum((blocks**2).mean(axis=1) - mean**2, 0.0))
    return np.concatenate([mean, std, mean - mean[:1]], axis=1)


#: Time constants (in blocks: 1, 3 and 10 s) of the causal exponential filters.
TIMESCALES: tuple[float, ...] = (3.33, 10.0, 33.3)
#: Blocks by which the elapsed-time input is divided (200 blocks = 60 s).
TIME_SCALE = 200.0


class FilterBank:
    """Causal temporal filters of the block features of ``n`` streams, O(1) per block.

    For block features ``f_k`` the bank outputs ``[f_k, e_1, e_2, e_3, max_k, min_k,
    k / TIME_SCALE]``: exponential moving averages ``e_j = e_j + (f_k - e_j) / tau_j``
    (temporal convolutions with exponential kernels of :data:`TIMESCALES`, started at
    ``f_0``), and the running maximum and minimum since the first block. The same
    arithmetic serves the batch (:func:`filter_bank`), the streaming and the batched
    (many environments) paths.

    :param n_features: features per block.
    :param n_streams: streams filtered side by side.
    """

    def __init__(self, n_features: int, n_streams: int = 1) -> None:
        self.n_features = n_features
        self.k = np.zeros(n_streams)
        self.ema = np.zeros((n_streams, len(TIMESCALES), n_features))
        self.high = np.full((n_streams, n_features), -np.inf)
        self.low = np.full((n_streams, n_features), np.inf)

    def reset(self, rows: np.ndarray | slice = slice(None)) -> None:
        """Forget the history of some streams (all by default)."""
        self.k[rows] = 0
        self.ema[rows] = 0.0
        self.high[rows] = -np.inf
        self.low[rows] = np.inf

    def push(self, f: np.ndarray, rows: np.ndarray | slice = slice(None)) -> np.ndarray:
        """The bank's outputs (m, D) for the next block's features ``f`` (m, F) of ``rows``."""
        fresh = self.k[rows] == 0
        ema = self.ema[rows]
        ema[fresh] = f[fresh, None, :]
        for j, tau in enumerate(TIMESCALES):
            ema[~fresh, j] += (f[~fresh] - ema[~fresh, j]) / tau
        self.ema[rows] = ema
        self.high[rows] = np.maximum(self.high[rows], f)
        self.low[rows] = np.minimum(self.low[rows], f)
        self.k[rows] += 1
        return np.concatenate(
            [f, ema.reshape(len(f), -1), self.high[rows], self.low[rows],
             self.k[rows][:, None] / TIME_SCALE], axis=1,
        )  # fmt: skip


def filter_bank(features: Sequence[np.ndarray]) -> list[np.ndarray]:
    """:class:`FilterBank`'s outputs (n_blocks_i, 6 F + 1) for every block of each stream's
    (n_blocks_i, F) features, all streams filtered side by side (one update per block index)."""
    n_features = features[0].shape[1]
    width = n_features * (3 + len(TIMESCALES)) + 1
    lengths = np.array([len(f) for f in features])
    bank = FilterBank(n_features, len(features))
    out = [np.empty((n, width)) for n in lengths]
    for k in range(int(lengths.max(initial=0))):
        rows = np.flatnonzero(lengths > k)
        pushed = bank.push(np.array([features[i][k] for i in rows]), rows)
        for i, row in zip(rows.tolist(), pushed, strict=True):
            out[i][k] = row
    return out
