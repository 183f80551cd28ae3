"""Random causal convolutions of a screwing stream's block means, MiniRocket's kernels made causal.

MiniRocket (Dempster et al., 2021) convolves a series with fixed length-9 kernels (weight 2
on three taps, -1 on the other six) at several dilations, over random sums of channels,
and pools each response as the proportion of positive values (PPV) above a bias drawn
from the training responses' quantiles. Here the series is a stream's block means minus
its first block's (standardised per channel), each kernel reads only the current block
and the past (its taps lie 0, d, ..., 8 d blocks back; before the stream began, the first
block's value), and the PPV is an exponential average over the blocks seen so far, so a
stream costs O(1) work per block (:class:`ConvolutionState`: a ring buffer of the last
:data:`HISTORY` blocks). The pieces are fitted once, on the training streams
(:meth:`RandomConvolutions.from_streams`); the filter bank
(:class:`~classifiers.stream_features.FilterBank`) appends their PPVs to its outputs.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, replace
from itertools import combinations

import numpy as np

#: Taps of every kernel.
KERNEL_LENGTH = 9
#: MiniRocket's 84 kernels: weight 2 on three of the nine taps, -1 on the other six (each
#: sums to 0, so a constant series gives 0).
KERNEL_WEIGHTS = np.array(
    [[2.0 if t in taps else -1.0 for t in range(KERNEL_LENGTH)]
     for taps in combinations(range(KERNEL_LENGTH), 3)]
)  # fmt: skip
#: Dilations, in blocks of 0.3 s: a kernel spans 2.4 s to 38 s.
DILATIONS: tuple[int, ...] = (1, 2, 4, 8, 16)
#: Blocks of each PPV's exponential average (3 s).
PPV_TAU = 10.0
#: Blocks a stream keeps: the longest kernel's span.
HISTORY = (KERNEL_LENGTH - 1) * max(DILATIONS) + 1
#: Most channels summed into one kernel's input.
MAX_CHANNELS = 3
#: The biases' quantile levels are drawn uniformly from this range of the training responses.
BIAS_LEVELS = (0.1, 0.9)
#: Streams run side by side at once by :func:`in_groups`: their states and their outputs
#: are what is held (a 60 s stream's filter-bank outputs with 400 convolutions: about 1 MB).
STREAMS_AT_ONCE = 256


@dataclass(frozen=True, eq=False)
class RandomConvolutions:
    """Fitted random convolutions (the arrays are read-only once fitted).

    :param weights: (K, :data:`KERNEL_LENGTH`) each kernel's weights, oldest tap first.
    :param dilations: (K,) each kernel's dilation in blocks.
    :param mixing: (C, K) 1 where channel ``c`` is summed into kernel ``j``'s input.
    :param center: (C,) the training block means' (minus the first block's) mean.
    :param scale: (C,) their standard deviation.
    :param biases: (K,) the level each response is compared with.
    """

    weights: np.ndarray
    dilations: np.ndarray
    mixing: np.ndarray
    center: np.ndarray
    scale: np.ndarray
    biases: np.ndarray

    @property
    def n_kernels(self) -> int:
        """K, the outputs per block."""
        return len(self.biases)

    @classmethod
    def from_streams(
        cls, relative: Sequence[np.ndarray], n_kernels: int, seed: int
    ) -> RandomConvolutions:
        """Draw ``n_kernels`` kernels, dilations and channel sums, and fit the
        standardisation and the biases on training streams.

        :param relative: per training stream, (n_blocks, C) block means minus the first block's.
        :param n_kernels: K.
        :param seed: the draws' seed.
        """
        if n_kernels < 1:
            raise ValueError(f"n_kernels must be at least 1, got {n_kernels}")
        stacked = np.concatenate(relative)
        c = stacked.shape[1]
        rng = np.random.default_rng(seed)
        rows, dilations = np.empty(n_kernels, np.int64), np.empty(n_kernels, np.int64)
        mixing = np.zeros((c, n_kernels))
        for j in range(n_kernels):
            rows[j] = rng.integers(len(KERNEL_WEIGHTS))
            dilations[j] = rng.choice(DILATIONS)
            size = int(rng.integers(1, min(MAX_CHANNELS, c) + 1))
            mixing[rng.choice(c, size=size, replace=False), j] = 1.0
        unbiased = cls(KERNEL_WEIGHTS[rows], dilations, mixing, stacked.mean(axis=0),
                       stacked.std(axis=0) + 1e-9, np.zeros(n_kernels))  # fmt: skip
        responses, start = np.empty((len(stacked), n_kernels)), 0
        for response in in_groups(
            lambda n: ConvolutionState(unbiased, n).respond, relative, n_kernels
        ):
            responses[start : start + len(response)] = response
            start += len(response)
        levels = rng.uniform(*BIAS_LEVELS, n_kernels)
        biases = np.array([np.quantile(responses[:, j], levels[j]) for j in range(n_kernels)])
        fitted = replace(unbiased, biases=biases)
        for value in vars(fitted).values():
            value.setflags(write=False)
        return fitted


class ConvolutionState:
    """The convolutions' state for ``n_streams`` streams side by side, O(1) per block.

    :param convolutions: the fitted convolutions.
    :param n_streams: streams side by side.
    """

    def __init__(self, convolutions: RandomConvolutions, n_streams: int) -> None:
        self.convolutions = convolutions
        # kernels that sum the same channels share one input series: the ring keeps each
        # distinct sum once (U of them), and all the kernels' taps are one gather from it
        sums, sum_of = np.unique(convolutions.mixing.T, axis=0, return_inverse=True)
        self._sums = sums.T  # (C, U)
        width = HISTORY * len(sums)
        self.k = np.zeros(n_streams, np.int64)
        self.history = np.zeros((n_streams, width))  # each row block-major: (HISTORY, U)
        self.share = np.zeros((n_streams, convolutions.n_kernels))
        lags = (KERNEL_LENGTH - 1 - np.arange(KERNEL_LENGTH))[:, None] * convolutions.dilations
        # per ring position of the newest block: each (tap, kernel)'s index in a stream's row;
        # int32 where the flat index fits (half the index arithmetic's memory traffic)
        index = np.int32 if n_streams * width < np.iinfo(np.int32).max else np.int64
        ring = (np.arange(HISTORY)[:, None, None] - lags) % HISTORY
        self._taps = (ring * len(sums) + sum_of).astype(index)  # (HISTORY, 9, K)
        self._row_starts = np.arange(n_streams, dtype=index) * index(width)
        self._weights = np.ascontiguousarray(convolutions.weights.T)  # (9, K)

    def reset(self, rows: np.ndarray | slice = slice(None)) -> None:
        """Forget the history of some streams (all by default)."""
        self.k[rows] = 0
        self.history[rows] = 0.0
        self.share[rows] = 0.0

    def respond(self, relative: np.ndarray, rows: np.ndarray | slice = slice(None)) -> np.ndarray:
        """The raw responses (m, K) to the next block of ``rows``, given its channel means
        minus the stream's first block's, ``relative`` (m, C)."""
        conv = self.convolutions
        if isinstance(rows, slice):
            rows = np.arange(len(self.k))[rows]
        x = (relative - conv.center) / conv.scale
        summed = np.zeros((len(rows), self._sums.shape[1]))
        for c in range(x.shape[1]):  # an explicit order: equal bits for any number of rows
            summed += x[:, c, None] * self._sums[c]
        k = self.k[rows]
        fresh = k == 0  # the past before the stream: its first block
        if fresh.any():
            self.history[rows[fresh]] = np.tile(summed[fresh], HISTORY)
        u = summed.shape[1]
        self.history[rows[:, None], (k % HISTORY)[:, None] * u + np.arange(u)] = summed
        # one flat gather is several times faster than indexing the 2-D ring
        flat = self._row_starts[rows][:, None, None] + self._taps[k % HISTORY]
        taps = np.take(self.history.ravel(), flat)  # (m, 9, K), C-contiguous
        # the taps are summed in their order for each kernel (the kernel axis innermost): the
        # same additions for any number of rows, which tests/test_random_convolutions.py checks
        out = np.einsum("mtk,tk->mk", taps, self._weights)
        self.k[rows] = k + 1
        return out

    def push(self, relative: np.ndarray, rows: np.ndarray | slice = slice(None)) -> np.ndarray:
        """The PPVs (m, K) after the next block of ``rows`` (see :meth:`respond`): each
        response's share above its bias, averaged exponentially over :data:`PPV_TAU`
        blocks and started at the first block's."""
        fresh = (self.k[rows] == 0)[:, None]
        positive = (self.respond(relative, rows) > self.convolutions.biases).astype(np.float64)
        share = self.share[rows]
        share = np.where(fresh, positive, share + (positive - share) / PPV_TAU)
        self.share[rows] = share
        return share


def side_by_side(
    push: Callable[[np.ndarray, np.ndarray], np.ndarray],
    features: Sequence[np.ndarray],
    width: int,
) -> list[np.ndarray]:
    """The batch path of a per-block state: ``push(block_features, rows)``'s (m, width)
    outputs for every block of each stream's (n_blocks_i, F) features, the streams side by
    side (one call per block index, the streams still running at it)."""
    lengths = np.array([len(f) for f in features])
    out = [np.empty((n, width)) for n in lengths]
    for k in range(int(lengths.max(initial=0))):
        rows = np.flatnonzero(lengths > k)
        pushed = push(np.array([features[i][k] for i in rows]), rows)
        for i, row in zip(rows.tolist(), pushed, strict=True):
            out[i][k] = row
    return out


def in_groups(
    make_push: Callable[[int], Callable[[np.ndarray, np.ndarray], np.ndarray]],
    features: Sequence[np.ndarray],
    width: int,
) -> Iterator[np.ndarray]:
    """:func:`side_by_side`'s outputs, stream by stream, run :data:`STREAMS_AT_ONCE` streams
    at a time, each group with a fresh state ``make_push(n_streams)``: memory holds one
    group's states and outputs, whatever the number of streams (a stream's outputs do not
    depend on the streams beside it)."""
    for start in range(0, len(features), STREAMS_AT_ONCE):
        group = features[start : start + STREAMS_AT_ONCE]
        yield from side_by_side(make_push(len(group)), group, width)
