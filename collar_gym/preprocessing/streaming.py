"""The pre-processing of a stream, kept up to date sample by sample (online scoring).

:meth:`Pipeline.transform_prefix` with ``pad=False`` maps the first ``t`` samples of an
episode to its complete model rows, recomputing contact detection and PAA over the whole
prefix at every call. :class:`StreamingTransform` gives the same rows at the cost of the new
samples only:

- the contact detector runs on new samples: the free-air centre and threshold are fixed
  once the baseline is complete, each new sample adds one deviation, and a contact is the
  first run of ``min_contact_samples`` above the threshold (the functions of
  :mod:`~collar_gym.preprocessing.sync`, so the index is the batch detector's);
- after contact, the running sums of the selected channels grow by the new samples, and
  only the PAA segments completed by them are computed (:func:`~.paa.paa_segments`, the
  code of :func:`~.paa.paa`) and normalised.

Both paths do the same floating-point operations on the same values, so their rows are
equal (tested on every prefix), not merely close.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from collar_gym.preprocessing.paa import paa_segments
from collar_gym.preprocessing.sync import FORCE_CHANNELS, contact_baseline, deviation, first_run

if TYPE_CHECKING:
    from collar_gym.preprocessing.pipeline import Pipeline


def complete_rows(pipeline: Pipeline, seen: int | np.ndarray) -> int | np.ndarray:
    """The model rows complete after ``seen`` samples past contact (an int or an array of them).

    ``floor(min(seen, length) * segments / length)``, or ``min(seen, length)`` without PAA:
    a segment counts once its whole span has been seen.
    """
    seen = np.minimum(seen, pipeline.length)
    rows = seen if pipeline.segments is None else seen * pipeline.segments // pipeline.length
    return int(rows) if np.ndim(rows) == 0 else rows


class StreamingTransform:
    """:meth:`Pipeline.transform_prefix` (``pad=False``) of a growing stream, incrementally.

    ``update(samples)`` adds samples and returns the rows they completed; :attr:`rows`
    holds every complete row so far, equal to ``pipeline.transform_prefix(stream,
    channels, pad=False)`` of the whole stream seen. ``reset()`` starts a new episode.

    :param pipeline: a fitted pipeline with a fixed ``length``.
    :param channels: the names of the stream's columns (any order, a superset of what the
        pipeline reads); None: the channels it was fitted on.
    """

    def __init__(self, pipeline: Pipeline, channels: Sequence[str] | None = None) -> None:
        self.channels = pipeline._stream_channels(channels)
        if pipeline.length is None:
            raise ValueError("streaming needs a pipeline with a fixed length (length=None given)")
        self.pipeline = pipeline
        self._select = [self.channels.index(c) for c in pipeline.channels_]
        self._force = [self.channels.index(c) for c in FORCE_CHANNELS] if pipeline.sync else []
        width = len(pipeline.channels_)
        # What the batch path computes on: the first `length` samples past contact, their running
        # sums, and the normalised rows (float32, as transform_prefix returns them).
        self._x = np.empty((pipeline.length, width))
        self._cum = np.zeros((pipeline.length + 1, width))
        self._rows = np.empty((complete_rows(pipeline, pipeline.length), width), dtype=np.float32)
        self.reset()

    def reset(self) -> None:
        """Forget the stream: a new episode starts."""
        self.t = 0
        self.k = 0
        self._seen = 0  # samples past contact copied into _x (at most `length`)
        self._start: int | None = None if self.pipeline.sync else 0
        # Until contact: the samples a contact could still start at, from stream index _first on
        # (all of them until the baseline is complete, then the last min_contact_samples - 1
        # compared and the new ones), and whether each compared one is above the threshold.
        self._pending = np.empty((0, len(self.channels)))
        self._above = np.empty(0, dtype=bool)
        self._first = 0
        self._centre: np.ndarray | None = None
        self._thr = 0.0

    @property
    def contact_index(self) -> int | None:
        """The sample index of the detected first contact, once found (0 without sync)."""
        return self._start

    @property
    def rows(self) -> np.ndarray:
        """Every complete row so far, float32 (k, C) (a view: copy it to keep it)."""
        return self._rows[: self.k]

    def update(self, samples: np.ndarray) -> np.ndarray:
        """Add samples (n, C_in) in ``channels`` order; return the rows they completed.

        :return: float32 (m, C), the rows ``k - m .. k - 1`` of :attr:`rows` (a view); ``m``
            is 0 on most samples (a segment spans ``length / segments`` samples).
        """
        x = np.asarray(samples, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != len(self.channels):
            raise ValueError(
                f"expected samples of shape (n, {len(self.channels)}), got {np.shape(samples)}"
            )
        self.t += len(x)
        if self._start is None:
            self._detect(x)
            if self._start is None:
                return self._rows[:0]
            x = self._pending[self._start - self._first :]  # the samples from contact on
        return self._advance(x[:, self._select])

    def _detect(self, x: np.ndarray) -> None:
        """Keep ``x``, and look for the contact among the samples not yet compared.

        Its cost is that of the new samples: the older ones are compared once, and only the
        last ``min_contact_samples - 1`` of them are kept (a run may have begun there).
        """
        p = self.pipeline
        self._pending = np.concatenate([self._pending, x])
        if self.t < max(p.baseline_samples, p.min_contact_samples):
            return  # the baseline is not complete: a contact found now could still move
        if self._centre is None:  # nothing was dropped yet: the baseline is the first samples
            self._centre, self._thr = contact_baseline(
                self._pending[: p.baseline_samples, self._force], p.contact_threshold, p.contact_k
            )
        new = self._pending[len(self._above) :, self._force]
        self._above = np.concatenate([self._above, deviation(new, self._centre) > self._thr])
        hit = first_run(self._above, p.min_contact_samples)
        if hit is not None:
            self._start = self._first + hit
            return
        drop = max(0, len(self._above) - p.min_contact_samples + 1)
        self._pending, self._above = self._pending[drop:], self._above[drop:]
        self._first += drop

    def _advance(self, x: np.ndarray) -> np.ndarray:
        """Append samples past contact (selected channels) and compute the rows they complete."""
        p = self.pipeline
        n = min(len(x), p.length - self._seen)
        s0, s1 = self._seen, self._seen + n
        if n:
            self._x[s0:s1] = x[:n]
            # continue the cumulative sum exactly as np.cumsum over the whole series would
            self._cum[s0 : s1 + 1] = np.cumsum(
                np.concatenate([self._cum[s0 : s0 + 1], x[:n]]), axis=0
            )
            self._seen = s1
        k0, k1 = self.k, complete_rows(p, self._seen)
        if k1 == k0:
            return self._rows[k0:k0]
        if p.segments is None:
            new = self._x[k0:k1]
        else:
            seen = self._x[: self._seen]
            new = paa_segments(self._cum, seen, p.length, p.segments, k0, k1)
        self._rows[k0:k1] = p._finish(new)
        self.k = k1
        return self._rows[k0:k1]


def prefix_rows(
    pipeline: Pipeline, signals: np.ndarray, channels: Sequence[str] | None = None
) -> np.ndarray:
    """The complete rows after each sample of a recorded stream: :attr:`StreamingTransform.k`
    after sample ``t``, for every ``t`` at once (to replay recorded episodes quickly).

    The detector is causal, so a prefix finds the whole stream's contact ``c`` as soon as it
    holds the baseline and the ``min_contact_samples`` samples from ``c`` on, and none before.

    :param pipeline: a fitted pipeline with a fixed ``length``.
    :param signals: the (T, C_in) samples of the stream.
    :param channels: the names of the columns of ``signals``; None: the fitted input channels.
    :return: int64 (T,), entry ``t`` the rows complete once samples ``0..t`` are seen.
    """
    names = pipeline._stream_channels(channels)
    if pipeline.length is None:
        raise ValueError("streaming needs a pipeline with a fixed length (length=None given)")
    signals = np.asarray(signals)
    if signals.ndim != 2 or signals.shape[1] != len(names):
        raise ValueError(
            f"expected signals of shape (T, {len(names)}) for {list(names)}, got {signals.shape}"
        )
    seen = np.arange(1, len(signals) + 1)
    if not pipeline.sync:
        start, found = 0, 1
    else:
        start = pipeline._contact(signals, names)
        if start is None:
            return np.zeros(len(signals), dtype=np.int64)
        found = max(pipeline.baseline_samples, start + pipeline.min_contact_samples)
    rows = complete_rows(pipeline, np.maximum(seen - start, 0))
    return np.where(seen >= found, rows, 0).astype(np.int64)
