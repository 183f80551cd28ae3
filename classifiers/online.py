"""Scoring the stream seen so far, at every control step.

How a prefix becomes a model input (the choice agents rely on):

1. The prefix is synchronised like a whole episode: nothing is scored before the first
   contact is detected. The detector (:mod:`collar_gym.preprocessing.sync`) is causal
   once the free-air baseline is complete, so the contact found on a prefix is the one
   found on the whole episode; it is looked for from ``baseline_samples`` samples on.
2. Only **complete** PAA segments are used: after ``t'`` samples past contact the model
   has ``k = floor(min(t', length) * segments / length)`` rows, and these rows equal the
   first ``k`` rows of the whole episode's input (:meth:`Pipeline.transform_prefix` with
   ``pad=False``, kept up to date incrementally by
   :class:`~collar_gym.preprocessing.streaming.StreamingTransform`: contact detection and
   PAA on the new samples only). A segment (25 samples = 300 ms by default) that is still
   filling is not used, so a verdict never rests on a half-averaged segment; between
   segment ends the probability stays the same and the model does not run.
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
layers read the whole flattened input, so a cache would not save the dense part; the
attention of the Transformer and ViT reads every token, and the held tail changes with
each new row). They run through a trace of their forward at the one online input shape
(:func:`fixed_input_forward`), which removes Python's per-layer overhead, most of the
cost of a small Transformer or ViT at batch 1, and computes the same operations.
"""

from __future__ import annotations

import math
import warnings
import weakref
from collections.abc import Callable, Sequence

import numpy as np
import torch
from torch import nn

from classifiers.artifacts import Artifact
from collar_gym.data import Episode
from collar_gym.preprocessing.streaming import StreamingTransform, prefix_rows


class OnlineScorer:
    """Per-step class probabilities of one episode as it streams in.

    ``reset()`` at the start of each episode, then ``update(samples)`` with each new sample
    (C,) or chunk (n, C) in ``channels`` order; each call returns the probabilities (one per
    class name of the artifact) given everything seen so far.

    Per sample, the pre-processing does the work of the new samples only
    (:class:`~collar_gym.preprocessing.streaming.StreamingTransform`); the model runs only
    when a segment completes, on an input tensor kept between calls and rewritten in place
    (new rows, then the last row held to the end), or, for the LSTM, on the new rows alone.

    :param artifact: the trained classifier and its pre-processing.
    :param channels: names of the stream's columns; None: the pipeline's input channels.
    :param trace: run a fixed-input model through a TorchScript trace of its forward at
        the scorer's one input shape (1, L, C) (:func:`fixed_input_forward`): the same
        operations without Python's per-layer overhead, about half the time of a small
        Transformer or ViT; False runs the module itself.
    """

    def __init__(
        self, artifact: Artifact, channels: Sequence[str] | None = None, trace: bool = True
    ) -> None:
        self.artifact = artifact
        self.channels = tuple(artifact.pipeline.input_channels_ if channels is None else channels)
        missing = [c for c in artifact.required_channels if c not in self.channels]
        if missing:
            raise ValueError(
                f"the stream lacks channels {missing}; the classifier needs {list(artifact.required_channels)}"
            )
        self.model = artifact.classifier.model_.eval()
        self.length = artifact.classifier.length_
        self.stream = StreamingTransform(artifact.pipeline, self.channels)
        device = next(self.model.parameters()).device
        # inference tensors (written in place under inference mode only)
        with torch.inference_mode():
            self._x = torch.zeros((1, self.length, len(artifact.channels)), device=device)
            self._lengths = torch.zeros(1, dtype=torch.int64, device=device)
        self._forward = self.model
        if trace and not self.model.incremental:
            self._forward = fixed_input_forward(self.model, self._x.shape)
        self.reset()

    def reset(self) -> None:
        """Forget the stream: a new episode starts."""
        self.stream.reset()
        self._state = None
        self._proba = self.artifact.priors.copy()

    @property
    def t(self) -> int:
        """Samples seen."""
        return self.stream.t

    @property
    def k(self) -> int:
        """Complete model rows scored so far."""
        return self.stream.k

    @property
    def ready(self) -> bool:
        """True once at least one complete segment has been scored (before: the priors)."""
        return self.k > 0

    @property
    def contact_index(self) -> int | None:
        """The sample index of the detected first contact, once found."""
        return self.stream.contact_index

    def update(self, samples: np.ndarray) -> np.ndarray:
        """Add one sample (C,) or a chunk (n, C); return the class probabilities now.

        :raises ValueError: for samples of the wrong width or with NaN/infinite values.
        """
        x = np.asarray(samples, dtype=np.float32)  # recordings are float32: score what they hold
        x = x[None] if x.ndim == 1 else x
        if x.ndim != 2 or x.shape[1] != len(self.channels):
            raise ValueError(
                f"expected samples of shape ({len(self.channels)},) or (n, {len(self.channels)}), got {np.shape(samples)}"
            )
        if not np.all(np.isfinite(x)):
            raise ValueError(f"samples {self.t}..{self.t + len(x) - 1} hold NaN or infinite values")
        new = self.stream.update(x)
        if len(new):
            self._proba = self._score(new)
        return self._proba.copy()

    def _score(self, new: np.ndarray) -> np.ndarray:
        """Probabilities once rows ``k - len(new) .. k - 1`` have completed."""
        k = self.k
        with torch.inference_mode():
            rows = torch.from_numpy(new).to(self._x.device)
            if self.model.incremental:
                logits, self._state = self.model.step(rows[None], self._state)
            else:  # the held prefix of hold_after, built in place
                self._x[0, k - len(new) : k] = rows
                self._x[0, k:] = self._x[0, k - 1]
                self._lengths[0] = k
                logits = self._forward(self._x, self._lengths)
            proba = torch.softmax(logits, dim=1).double().cpu().numpy()
        return self.artifact.expand(proba)[0]


#: Traces of fixed-input models, made once per model (scorers are made once per episode).
_TRACES: weakref.WeakKeyDictionary[nn.Module, tuple[tuple, torch.jit.ScriptModule]] = (
    weakref.WeakKeyDictionary()
)


def fixed_input_forward(model: nn.Module, shape: Sequence[int]) -> Callable:
    """``model``'s forward traced for inputs of one ``shape`` (batch, L, C), in eval mode.

    The trace records the ATen operations the module runs (the models' Python branches
    depend on shapes only, fixed here), shares the module's parameters, and skips Python's
    per-module and per-attention-call overhead. Made under inference mode, it selects the
    same kernels as the module, and is checked against it once on a fixed input.

    :raises RuntimeError: when the trace and the module disagree (beyond 1e-6).
    """
    device = next(model.parameters()).device
    key = (tuple(shape), device)
    cached = _TRACES.get(model)
    if cached is not None and cached[0] == key:
        return cached[1]
    x = torch.linspace(-3.0, 3.0, math.prod(shape), device=device).reshape(tuple(shape))
    lengths = torch.full((shape[0],), shape[1], dtype=torch.int64, device=device)
    with torch.inference_mode(), warnings.catch_warnings():
        # shape-only branches (TracerWarning) and the API's deprecation notice
        warnings.simplefilter("ignore")
        traced = torch.jit.trace(model.eval(), (x, lengths), check_trace=False)
        if not torch.allclose(traced(x, lengths), model(x, lengths), rtol=0.0, atol=1e-6):
            raise RuntimeError(f"the trace of {type(model).__name__} differs from the module")
    _TRACES[model] = (key, traced)
    return traced


def score_prefixes(artifact: Artifact, episode: Episode) -> np.ndarray:
    """The probabilities an :class:`OnlineScorer` returns after each sample of ``episode``.

    Computed in one batch (one forward per distinct prefix), for replaying recorded
    episodes quickly; equal to feeding the samples one by one to ``update``.

    :return: float64 (T, n_classes), row ``t`` after samples ``0..t``.
    """
    artifact.check_episode(episode)
    ks = prefix_rows(artifact.pipeline, episode.signals, episode.channels)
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
