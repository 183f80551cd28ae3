"""Scoring the stream seen so far, at every control step.

How a prefix becomes a model input (the choice agents rely on):

1. The prefix is synchronised like a whole episode: nothing is scored before the first
   contact is detected. The detector (:mod:`collar_gym.preprocessing.sync`) is causal
   once the free-air baseline is complete, so the contact found on a prefix is the one
   found on the whole episode; it is looked for from ``baseline_samples`` samples on.
2. Only **complete** PAA segments are used: after ``t'`` samples past contact the model
   has ``k = floor(min(t', length) * segments / length)`` rows, and these rows equal the
   first ``k`` rows of the whole episode's input (:meth:`Pipeline.transform_prefix` with
   ``pad=False``). A segment (270 ms by default) that is still filling is not used, so a
   verdict never rests on a half-averaged segment; between segment ends the probability
   stays the same.
3. Fixed-input models (MLP, CNN, Transformer, ViT) see those ``k`` rows with the last one
   held up to the full length ``L``; the LSTM reads the ``k`` rows alone, advancing its
   recurrent state by the new rows only (incremental: one LSTM step per new segment).
4. Before the first complete segment the scorer returns the artifact's class priors (the
   training class frequencies): no information yet. After ``length`` samples past contact
   the input is complete and the probability no longer changes.

Training for it: :class:`~classifiers.TimeSeriesClassifier` with ``prefix_augmentation=p``
replaces a share ``p`` of each batch by prefixes cut the same way, a uniform number of
rows ``k`` in 1..L held to L (:func:`~classifiers.estimator.hold_after`): exactly the
inputs of step 3, so the model is trained on what it is queried with.

The non-recurrent models recompute on the held prefix when a segment completes (causal
convolution caches are not implemented: the CNN's convolutions are centred and its dense
layers read the whole flattened input, so a cache would not save the dense part).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from classifiers.artifacts import Artifact
from classifiers.estimator import hold_after
from collar_gym.data import Episode
from collar_gym.preprocessing.sync import FORCE_CHANNELS, first_contact_index


class PrefixClock:
    """Counts the complete model rows of a growing stream: the contact, then whole segments.

    :param artifact: gives the pipeline's synchronisation, length and segment settings.
    :param channels: the names of the stream's columns.
    """

    def __init__(self, artifact: Artifact, channels: Sequence[str]) -> None:
        pipe = artifact.pipeline
        if pipe.length is None:
            raise ValueError(
                "online scoring needs a pipeline with a fixed length (length=None given)"
            )
        self.pipe = pipe
        self.force_idx = [list(channels).index(c) for c in FORCE_CHANNELS] if pipe.sync else []
        self.reset()

    def reset(self) -> None:
        self.start: int | None = None if self.pipe.sync else 0

    def rows(self, stream: np.ndarray) -> int:
        """Complete model rows once the stream holds the samples ``stream`` (t, C)."""
        p = self.pipe
        t = len(stream)
        if self.start is None:
            if (
                t < p.baseline_samples
            ):  # the baseline is not final yet: a contact found now may move
                return 0
            self.start = first_contact_index(
                stream[:, self.force_idx],
                p.contact_threshold,
                p.contact_k,
                p.baseline_samples,
                p.min_contact_samples,
            )
            if self.start is None:
                return 0
        seen = min(t - self.start, p.length)
        return seen if p.segments is None else seen * p.segments // p.length


class OnlineScorer:
    """Per-step class probabilities of one episode as it streams in.

    ``reset()`` at the start of each episode, then ``update(samples)`` with each new sample
    (C,) or chunk (n, C) in ``channels`` order; each call returns the probabilities (one per
    class name of the artifact) given everything seen so far.

    :param artifact: the trained classifier and its pre-processing.
    :param channels: names of the stream's columns; None: the pipeline's input channels.
    """

    def __init__(self, artifact: Artifact, channels: Sequence[str] | None = None) -> None:
        self.artifact = artifact
        self.channels = tuple(artifact.pipeline.input_channels_ if channels is None else channels)
        missing = [c for c in artifact.required_channels if c not in self.channels]
        if missing:
            raise ValueError(
                f"the stream lacks channels {missing}; the classifier needs {list(artifact.required_channels)}"
            )
        self.model = artifact.classifier.model_
        self.length = artifact.classifier.length_
        self.clock = PrefixClock(artifact, self.channels)
        self.reset()

    def reset(self) -> None:
        """Forget the stream: a new episode starts."""
        self._buf = np.empty((1024, len(self.channels)), dtype=np.float32)
        self.t = 0
        self.k = 0
        self._state = None
        self._proba = self.artifact.priors.copy()
        self.clock.reset()

    @property
    def ready(self) -> bool:
        """True once at least one complete segment has been scored (before: the priors)."""
        return self.k > 0

    @property
    def contact_index(self) -> int | None:
        """The sample index of the detected first contact, once found."""
        return self.clock.start

    def update(self, samples: np.ndarray) -> np.ndarray:
        """Add one sample (C,) or a chunk (n, C); return the class probabilities now.

        :raises ValueError: for samples of the wrong width or with NaN/infinite values.
        """
        x = np.asarray(samples, dtype=np.float32)
        x = x[None] if x.ndim == 1 else x
        if x.ndim != 2 or x.shape[1] != len(self.channels):
            raise ValueError(
                f"expected samples of shape ({len(self.channels)},) or (n, {len(self.channels)}), got {np.shape(samples)}"
            )
        if not np.all(np.isfinite(x)):
            raise ValueError(f"samples {self.t}..{self.t + len(x) - 1} hold NaN or infinite values")
        if self.t + len(x) > len(self._buf):
            grown = np.empty(
                (max(2 * len(self._buf), self.t + len(x)), len(self.channels)), dtype=np.float32
            )
            grown[: self.t] = self._buf[: self.t]
            self._buf = grown
        self._buf[self.t : self.t + len(x)] = x
        self.t += len(x)
        stream = self._buf[: self.t]
        k = self.clock.rows(stream)
        if k > self.k:
            rows = self.artifact.pipeline.transform_prefix(stream, self.channels, pad=False)
            if len(rows) != k:  # the pipeline and the clock must agree on what is complete
                raise RuntimeError(
                    f"pipeline gave {len(rows)} complete rows where {k} were expected"
                )
            self._proba = self._score(rows)
            self.k = k
        return self._proba.copy()

    def _score(self, rows: np.ndarray) -> np.ndarray:
        with torch.inference_mode():
            device = next(self.model.parameters()).device
            if self.model.incremental:
                new = torch.as_tensor(rows[self.k :][None], device=device)
                logits, self._state = self.model.step(new, self._state)
            else:
                x = torch.zeros((1, self.length, rows.shape[1]), device=device)
                x[0, : len(rows)] = torch.as_tensor(rows, device=device)
                lengths = torch.tensor([len(rows)], device=device)
                logits = self.model(hold_after(x, lengths), lengths)
            proba = torch.softmax(logits, dim=1).double().cpu().numpy()
        return self.artifact.expand(proba)[0]


def score_prefixes(artifact: Artifact, episode: Episode) -> np.ndarray:
    """The probabilities an :class:`OnlineScorer` returns after each sample of ``episode``.

    Computed in one batch (one forward per distinct prefix), for replaying recorded
    episodes quickly; equal to feeding the samples one by one to ``update``.

    :return: float64 (T, n_classes), row ``t`` after samples ``0..t``.
    """
    artifact.check_episode(episode)
    clock = PrefixClock(artifact, episode.channels)
    ks = np.array(
        [clock.rows(episode.signals[: t + 1]) for t in range(len(episode))], dtype=np.int64
    )
    out = np.tile(artifact.priors, (len(episode), 1))
    if ks.max(initial=0) == 0:
        return out
    rows = artifact.pipeline.transform_prefix(episode.signals, episode.channels, pad=False)
    distinct = np.unique(ks[ks > 0])
    clf = artifact.classifier
    x = np.zeros((len(distinct), clf.length_, rows.shape[1]), dtype=np.float32)
    x[:, : len(rows)] = rows[: clf.length_]  # predict_proba holds each prefix's last row to the end
    proba = artifact.expand(clf.predict_proba(x, lengths=distinct))
    scored = ks > 0
    out[scored] = proba[np.searchsorted(distinct, ks[scored])]
    return out
