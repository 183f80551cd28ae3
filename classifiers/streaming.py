"""A streaming belief model: causal filters over the stream, one belief per step.

The paper's five models classify a whole (or padded) recording; an early decision needs a
belief after every new piece of the stream. :class:`StreamingBeliefModel` cuts the raw
stream into blocks of :data:`BLOCK` samples (0.3 s, the agents' decision step) and turns
each complete block into causal features: per channel the block's mean, its standard
deviation and its mean minus the first block's, and the block's process features
(:mod:`classifiers.stream_features`: the torque rise and, with the kinematics, the
forward rotation, the advance, the advance per degree, the rotation since the advance
stopped, the rotation and advance at the torque rise and over the blocks up to it) and,
where the settings ask for them (``TrainSettings.kernels``; none by default), random causal
convolutions of the block means (:mod:`classifiers.random_convolutions`, MiniRocket's
kernels made causal). A causal filter bank
(:class:`FilterBank`: temporal convolutions with exponential kernels of 1, 3 and 10 s,
running extremes and the elapsed time) summarises the history, and a small MLP
(:class:`BeliefNet`) turns what it reads of the bank (:data:`BANK_FEATURES`; by default
the process features' part), standardised and clipped (the bank's outputs have heavy
tails), into the class probabilities after every block, so:

- **training** sees every prefix of every training episode at once: the loss is the
  cross-entropy of the label at every block of every episode (each episode weighing 1,
  within it a block after the torque rise weighing ``1 + risen_weight`` times one before:
  before the rise a jam and a good mount look alike, see :func:`block_weights`);
- **online**, :class:`StreamingScorer` keeps the running sums of the current block and
  the filters' and process features' state, so a new sample costs O(1) work (one
  filter update and MLP step every :data:`BLOCK` samples), and its outputs equal the batch forward's at every prefix (tested);
- **cross-fitting** (:func:`cross_fit`) trains one model per fold of the training split
  and keeps each episode's beliefs from the model that did not see it (out-of-fold
  beliefs for every training episode), plus a final model on the whole split: the
  calibration and the stopping rules are fitted on the out-of-fold beliefs
  (:func:`agents.benchmark.fit_beliefs`, :mod:`agents.stopping`);
- **the end of the recording**: a belief after a block cannot know that no block will
  follow, yet once the robot's program has ended the whole attempt is seen, and what the
  last blocks show means more (a collar that stopped advancing has seated, not paused). An
  end head (:class:`~sklearn.ensemble.HistGradientBoostingClassifier` on the same bank
  outputs at each training episode's last complete block, ``TrainSettings.end_iterations``)
  gives the verdict on a complete recording: :meth:`StreamingBeliefModel.beliefs` and
  :meth:`StreamingScorer.end` return it, cross-fitted like the beliefs. It is a boosted
  model because on the default data's 383 training episodes an MLP on those rows told the
  outcomes apart no better than the per-block network (the benchmark notes hold the
  figures).

Inputs (:data:`INPUTS`): ``"ft"`` the paper's force/torque channels, ``"ft+kin"`` those
and the robot's kinematics (``z``, ``rotz``).
"""

from __future__ import annotations

import contextlib
import copy
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import torch
import torch.nn.functional as F
from sklearn.ensemble import HistGradientBoostingClassifier
from sklearn.model_selection import StratifiedKFold
from torch import nn

from classifiers.placement import torch_threads
from classifiers.random_convolutions import RandomConvolutions
from classifiers.stream_features import (
    BLOCK,
    BlockStream,
    FilterBank,
    block_features,
    filter_bank_outputs,
    relative_means,
)
from collar_gym.data import CLASSES, FT_CHANNELS, Dataset, Episode

#: Rows standardised at a time when the training inputs are built.
STANDARDISE_ROWS = 65_536
#: Fewest rows the network scores at once (:meth:`StreamingBeliefModel.forward`): MKL's
#: kernels for column-major batches gave the many-row batch's bits from 4 rows on in its
#: default mode, from 8 in its compatible mode (``MKL_CBWR=COMPATIBLE``) and with AVX2
#: alone, for widths 8 to 128 and 20 to 500 inputs; 64 leaves a margin.
FORWARD_ROWS = 64
#: The selectable inputs: channel names of each.
INPUTS: dict[str, tuple[str, ...]] = {"ft": FT_CHANNELS, "ft+kin": FT_CHANNELS + ("z", "rotz")}


class BeliefNet(nn.Module):
    """A per-block MLP over the filter bank's outputs (the filters carry the history).

    :param n_inputs: the bank's outputs per block.
    :param hidden: the width of its two hidden layers.
    :param dropout: the dropout rate after each hidden layer while training.
    """

    def __init__(self, n_inputs: int, hidden: int = 64, dropout: float = 0.0) -> None:
        super().__init__()
        self.layers = nn.Sequential(
            nn.Linear(n_inputs, hidden), nn.ReLU(), nn.Dropout(dropout),
            nn.Linear(hidden, hidden), nn.ReLU(), nn.Dropout(dropout),
            nn.Linear(hidden, len(CLASSES)),
        )  # fmt: skip

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Logits (..., 3) of (..., n_inputs) normalised bank outputs."""
        return self.layers(x)


@dataclass
class TrainSettings:
    """How a :class:`StreamingBeliefModel` is trained (every hyperparameter in one place).

    :param hidden: the MLP's width.
    :param epochs: passes over every block of every training episode.
    :param learning_rate: Adam's step size.
    :param weight_decay: Adam's L2 penalty.
    :param class_weight: ``"balanced"`` (inverse class frequency) or ``"none"``.
    :param batch: blocks per gradient step.
    :param seed: torch's seed (weights, batch order).
    :param threads: torch CPU threads while training.
    :param features: what the network reads of the filter bank (:data:`BANK_FEATURES`).
    :param dropout: the network's dropout rate while training.
    :param clip: the standardised inputs are clipped to ``[-clip, clip]``.
    :param risen_weight: a block after the torque rise weighs ``1 + risen_weight`` times a
        block before it (:func:`block_weights`).
    :param kernels: random causal convolutions of the block means the network also reads
        (:class:`~classifiers.random_convolutions.RandomConvolutions`; 0: none).
    :param kernel_seed: the convolutions' draws.
    :param end_iterations: boosting iterations of the end head (see the module docstring;
        0: none, the belief at a recording's end is the network's after its last block).
    :param end_learning_rate: the end head's learning rate.

    The defaults of ``dropout``, ``clip`` and ``risen_weight`` were chosen on the
    out-of-fold beliefs of the default data's training split, never on a test set; each
    input set's defaults are :data:`DEFAULT_SETTINGS`'s.
    """

    hidden: int = 32
    epochs: int = 10
    learning_rate: float = 2e-3
    weight_decay: float = 1e-3
    class_weight: str = "balanced"
    batch: int = 2048
    seed: int = 0
    threads: int = 1
    features: str = "process"
    dropout: float = 0.3
    clip: float = 3.0
    risen_weight: float = 4.0
    kernels: int = 0
    kernel_seed: int = 0
    end_iterations: int = 200
    end_learning_rate: float = 0.05


#: Each input set's default settings: the same for both. The random convolutions
#: (``kernels``) stay an option: with the kinematics' process features latched at the torque
#: rise they hid that signature from the network (with 400 of them it told a jam from a good
#: mount at the rise with an AUC of 0.78, without them 0.94); on the F/T channels alone they
#: never helped. Chosen on the out-of-fold beliefs of the default data's training split and
#: on 500 held-out simulated pins (seed 777), never on a test set.
DEFAULT_SETTINGS: dict[str, TrainSettings] = {"ft": TrainSettings(), "ft+kin": TrainSettings()}


@dataclass
class StreamingBeliefModel:
    """A trained causal belief model and its input normalisation.

    :param net: the per-block network.
    :param inputs: the input set's name (a key of :data:`INPUTS`).
    :param channels: the channel names it reads, in order.
    :param input_mean: (D,) training mean of the filter bank's outputs it reads.
    :param input_std: (D,) their training scale.
    :param prior: (3,) training class frequencies: the belief before the first complete block.
    :param settings: how it was trained.
    :param convolutions: the fitted random convolutions it reads (None: ``settings.kernels`` 0).
    :param end_head: the verdict on a complete recording from the bank outputs the network
        reads at its last complete block, unstandardised (None: ``settings.end_iterations`` 0).
    """

    net: BeliefNet
    inputs: str
    channels: tuple[str, ...]
    input_mean: np.ndarray
    input_std: np.ndarray
    prior: np.ndarray
    settings: TrainSettings = field(default_factory=TrainSettings)
    convolutions: RandomConvolutions | None = None
    end_head: HistGradientBoostingClassifier | None = None

    def normalise(self, bank: np.ndarray) -> np.ndarray:
        """The network's inputs (..., D), float32, from filter-bank outputs (..., width):
        standardised, clipped to ``[-clip, clip]`` (:class:`TrainSettings`)."""
        return _standardise(bank[..., self.columns], self.input_mean, self.input_std,
                            self.settings.clip)  # fmt: skip

    @cached_property
    def columns(self) -> np.ndarray:
        """The filter-bank outputs the network reads (:meth:`FilterBank.columns`)."""
        return self.bank(0).columns(self.settings.features)

    @cached_property
    def width(self) -> int:
        """The filter bank's outputs per block (:attr:`FilterBank.width`)."""
        return self.bank(0).width

    def bank(self, n_streams: int) -> FilterBank:
        """A fresh filter bank of this model's inputs for ``n_streams`` streams."""
        return FilterBank(self.channels, n_streams, self.convolutions)

    def forward(self, x: np.ndarray) -> np.ndarray:
        """The class probabilities (m, 3), float64, of the network's inputs ``x`` (m, D)
        (:meth:`normalise`): a row's are the same bits whatever rows are beside it.

        Torch's CPU matrix products pick their kernels by the batch's layout and size, and
        the kernels' sums round differently: the batch path has always scored column-major
        batches of many rows, so fewer than :data:`FORWARD_ROWS` rows (an online block) are
        scored padded to that many, column-major, on one thread (a few rows cost less than
        waking a second thread).
        """
        m = len(x)
        small = m < FORWARD_ROWS
        if small:
            x = np.concatenate([x, np.zeros((FORWARD_ROWS - m, np.shape(x)[1]), np.float32)])
        x = np.asfortranarray(x, dtype=np.float32)  # no copy of the batch path's inputs
        with torch.no_grad(), torch_threads(1) if small else contextlib.nullcontext():
            return torch.softmax(self.net(torch.from_numpy(x)).double(), dim=-1).numpy()[:m]

    def proba_blocks(self, streams: Sequence[np.ndarray]) -> list[np.ndarray]:
        """Batch forward: for each raw stream (T_i, C), (T_i // BLOCK + 1, 3) probabilities;
        row ``k`` is the belief after ``k`` complete blocks (row 0: the prior)."""
        return self.beliefs(streams)[0]

    def beliefs(self, streams: Sequence[np.ndarray]) -> tuple[list[np.ndarray], np.ndarray | None]:
        """:meth:`proba_blocks` and, with an end head, each stream's verdict (n, 3) as a
        complete recording (:meth:`proba_end`); else None.

        :param streams: raw (T_i, C) streams of :attr:`channels`, in that order.
        :raises ValueError: naming the first stream of another shape.
        """
        c = len(self.channels)
        for i, s in enumerate(streams):
            if np.ndim(s) != 2 or np.shape(s)[1] != c:
                raise ValueError(
                    f"stream {i} has shape {np.shape(s)}: expected (T, {c}), the channels "
                    f"{list(self.channels)} (episode_streams(episodes, model.channels))"
                )
        features = [block_features(s) for s in streams]
        lengths = [len(f) for f in features]
        # column-major, the layout the network's inputs have always had (a layout of its own
        # would move the forward's last bits)
        x = np.empty((sum(lengths), len(self.columns)), np.float32, order="F")
        last = np.zeros((len(streams), self.width))
        start = 0
        for i, output in enumerate(filter_bank_outputs(features, self.channels, self.convolutions)):
            x[start : start + len(output)] = self.normalise(output)
            start += len(output)
            if len(output):
                last[i] = output[-1]
        proba = self.forward(x)
        bounds = np.cumsum([0] + lengths)
        blocks = [
            np.vstack([self.prior, proba[a:b]])
            for a, b in zip(bounds[:-1], bounds[1:], strict=True)
        ]
        if self.end_head is None:
            return blocks, None
        return blocks, self.proba_end(last, np.array(lengths) > 0)

    def proba_end(self, bank: np.ndarray, seen: np.ndarray | None = None) -> np.ndarray:
        """The end head's class probabilities (m, 3) of recordings whose last complete block
        gave the filter-bank outputs ``bank`` (m, width); the prior for those that ``seen``
        (m,) marks as holding no complete block (None: all hold one)."""
        if self.end_head is None:
            raise ValueError("this model has no end head (settings.end_iterations 0)")
        if np.ndim(bank) != 2 or np.shape(bank)[1] != self.width:
            raise ValueError(
                f"expected the filter bank's outputs (m, {self.width}), got shape {np.shape(bank)}"
            )
        proba = np.tile(np.asarray(self.prior, dtype=np.float64), (len(bank), 1))
        rows = np.ones(len(bank), bool) if seen is None else np.asarray(seen, bool)
        if rows.any():
            found = np.zeros((int(rows.sum()), len(CLASSES)))
            found[:, self.end_head.classes_] = self.end_head.predict_proba(
                bank[rows][:, self.columns]
            )
            proba[rows] = found
        return proba

    def scorer(self) -> StreamingScorer:
        """A fresh online scorer of this model."""
        return StreamingScorer(self)


def _standardise(x: np.ndarray, mean: np.ndarray, std: np.ndarray, clip: float) -> np.ndarray:
    """The network's float32 inputs: ``x`` standardised, clipped to ``[-clip, clip]``."""
    return np.clip((x - mean) / std, -clip, clip).astype(np.float32)


def block_weights(risen: Sequence[np.ndarray], risen_weight: float) -> list[np.ndarray]:
    """Each episode's block weights, summing to 1: ``1 + risen_weight`` after the torque
    rise, 1 before it, normalised.

    :param risen: per episode, (n_blocks,) whether the torque had risen by each block.
    :param risen_weight: the extra weight of a block after the rise.
    """
    out = []
    for r in risen:
        w = 1.0 + risen_weight * np.asarray(r, dtype=np.float64)
        out.append(w / max(w.sum(), 1e-12))
    return out


def episode_streams(dataset: Dataset | Sequence[Episode], channels: Sequence[str]) -> list:
    """The raw (T, C) streams of ``channels`` of each episode."""
    out = []
    for e in dataset:
        idx = [e.channels.index(c) for c in channels]
        out.append(np.asarray(e.signals[:, idx], dtype=np.float64))
    return out


def train_model(
    episodes: Dataset | Sequence[Episode],
    inputs: str = "ft",
    settings: TrainSettings | None = None,
    progress: Callable[[str], None] | None = None,
) -> StreamingBeliefModel:
    """Train a streaming belief model on every prefix of every episode (see the module docstring).

    Each block of each episode is one training example labelled with the episode's
    outcome (its input summarises the prefix up to that block); an episode weighs 1 in
    all, times its class weight, split over its blocks by :func:`block_weights`.

    :param episodes: the training episodes.
    :param inputs: ``"ft"`` or ``"ft+kin"``.
    :param settings: hyperparameters (default: :data:`DEFAULT_SETTINGS`'s for ``inputs``).
    :param progress: receives a line every 10 epochs.
    """
    if inputs not in INPUTS:
        raise ValueError(f"unknown inputs {inputs!r}: expected one of {sorted(INPUTS)}")
    settings = settings or DEFAULT_SETTINGS[inputs]
    channels = INPUTS[inputs]
    episodes = list(episodes)
    if len(episodes) == 0:
        raise ValueError("no training episodes")
    labels = np.array([e.label for e in episodes])
    features = [block_features(s) for s in episode_streams(episodes, channels)]
    if settings.end_iterations and not all(len(f) for f in features):
        short = next(e.id for e, f in zip(episodes, features, strict=True) if not len(f))
        raise ValueError(
            f"episode {short!r} is shorter than one block ({BLOCK} samples): the end head "
            "needs every training recording's last block (or end_iterations 0)"
        )
    convolutions = (
        RandomConvolutions.from_streams([relative_means(f) for f in features], settings.kernels,
                               settings.kernel_seed)
        if settings.kernels else None
    )  # fmt: skip
    bank = FilterBank(channels, 0, convolutions)
    columns, risen = bank.columns(settings.features), bank.column("risen")
    lengths = [len(f) for f in features]
    # the columns read, every block of every episode, filled a few streams at a time; column-
    # major like the inputs have always been, so their mean, scale and batches keep every bit
    stacked = np.empty((sum(lengths), len(columns)), order="F")
    risen_flags, start = [], 0
    for output in filter_bank_outputs(features, channels, convolutions):
        stacked[start : start + len(output)] = output[:, columns]
        risen_flags.append(output[:, risen].copy())  # a view would keep the whole output
        start += len(output)
    ends = stacked[np.cumsum(lengths) - 1] if settings.end_iterations else None
    mean = stacked.mean(axis=0)
    # column by column (each column is contiguous): no full-size temporary
    std = np.concatenate([stacked[:, j : j + 1].std(axis=0) for j in range(len(columns))]) + 1e-6
    x = np.empty(stacked.shape, np.float32, order="F")
    for start in range(0, len(x), STANDARDISE_ROWS):  # no full-size float64 temporaries
        rows = slice(start, start + STANDARDISE_ROWS)
        x[rows] = _standardise(stacked[rows], mean, std, settings.clip)
    del stacked  # the float32 inputs are what training holds
    x = torch.from_numpy(x)
    y = torch.from_numpy(np.repeat(labels, lengths)).long()
    counts = np.bincount(labels, minlength=len(CLASSES)).astype(np.float64)
    prior = counts / counts.sum()
    class_w = (
        counts.sum() / (len(CLASSES) * np.maximum(counts, 1.0))
        if settings.class_weight == "balanced"
        else np.ones(len(CLASSES))
    )
    split = block_weights(risen_flags, settings.risen_weight)
    w = np.concatenate([class_w[y_i] * b for y_i, b in zip(labels, split, strict=True)])
    w = torch.from_numpy((w / w.mean()).astype(np.float32))
    with torch_threads(settings.threads):
        torch.manual_seed(settings.seed)
        net = BeliefNet(x.shape[1], settings.hidden, settings.dropout)
        optimiser = torch.optim.Adam(
            net.parameters(), lr=settings.learning_rate, weight_decay=settings.weight_decay
        )
        generator = torch.Generator().manual_seed(settings.seed)
        for epoch in range(settings.epochs):
            order = torch.randperm(len(x), generator=generator)
            for start in range(0, len(order), settings.batch):
                batch = order[start : start + settings.batch]
                loss = (
                    F.cross_entropy(net(x[batch]), y[batch], reduction="none") * w[batch]
                ).mean()
                optimiser.zero_grad()
                loss.backward()
                optimiser.step()
            if progress is not None and (epoch + 1) % 10 == 0:
                progress(
                    f"    streaming model ({inputs}): epoch {epoch + 1}/{settings.epochs}, "
                    f"loss {loss.item():.3f}"
                )
    net.eval()
    end_head = None
    if ends is not None:
        end_head = HistGradientBoostingClassifier(
            max_iter=settings.end_iterations, learning_rate=settings.end_learning_rate,
            early_stopping=False, random_state=settings.seed,
        ).fit(ends, labels)  # fmt: skip
    return StreamingBeliefModel(
        net, inputs, channels, mean, std, prior, copy.copy(settings), convolutions, end_head
    )


@dataclass
class CrossFit:
    """Out-of-fold beliefs of every training episode and the model trained on them all.

    :param model: trained on every training episode (what is deployed).
    :param oof: episode id -> (blocks + 1, 3) beliefs from the fold model that did not see it.
    :param folds: the number of folds.
    :param oof_end: episode id -> (3,) that fold model's end-head verdict (empty without an
        end head).
    """

    model: StreamingBeliefModel
    oof: dict[str, np.ndarray]
    folds: int
    oof_end: dict[str, np.ndarray] = field(default_factory=dict)


def cross_fit(
    episodes: Dataset | Sequence[Episode],
    inputs: str = "ft",
    folds: int = 5,
    settings: TrainSettings | None = None,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> CrossFit:
    """Out-of-fold beliefs over stratified folds, then a final model on every episode.

    :param episodes: the training episodes.
    :param inputs: ``"ft"`` or ``"ft+kin"``.
    :param folds: stratified folds (each episode is held out once).
    :param settings: hyperparameters of every model.
    :param seed: the folds' seed.
    :param progress: receives a line per model.
    """
    episodes = list(episodes)
    labels = np.array([e.label for e in episodes])
    if np.bincount(labels, minlength=len(CLASSES)).min() < folds:
        raise ValueError(
            f"cross-fitting over {folds} folds needs at least {folds} episodes of each class, "
            f"got {np.bincount(labels, minlength=len(CLASSES)).tolist()}"
        )
    oof: dict[str, np.ndarray] = {}
    oof_end: dict[str, np.ndarray] = {}
    splitter = StratifiedKFold(folds, shuffle=True, random_state=seed)
    for k, (fit_idx, held_idx) in enumerate(splitter.split(np.zeros(len(labels)), labels)):
        if progress is not None:
            progress(f"  cross-fitting ({inputs}): fold {k + 1}/{folds} ({len(fit_idx)} episodes)")
        model = train_model([episodes[i] for i in fit_idx], inputs, settings)
        held = [episodes[i] for i in held_idx]
        blocks, ends = model.beliefs(episode_streams(held, model.channels))
        for j, (e, p) in enumerate(zip(held, blocks, strict=True)):
            oof[e.id] = p
            if ends is not None:
                oof_end[e.id] = ends[j]
    if progress is not None:
        progress(f"  final streaming model ({inputs}) on all {len(episodes)} episodes")
    return CrossFit(train_model(episodes, inputs, settings), oof, folds, oof_end)


class StreamingScorer:
    """Online beliefs of one stream: O(1) work per sample (see the module docstring).

    Follows :class:`agents.common.belief.Scorer`'s protocol: ``reset()``, then
    ``update(rows)`` with the new raw rows (n, C) of :attr:`StreamingBeliefModel.channels`
    returns the probabilities (3,) after every complete block seen so far: the batch
    forward's (:meth:`StreamingBeliefModel.beliefs`) to the bit, however the rows are cut.

    :param model: the trained model.
    """

    def __init__(self, model: StreamingBeliefModel) -> None:
        self.model = model
        self._bank = model.bank(1)
        self._blocks = BlockStream(1, len(model.channels))
        self.reset()

    def reset(self) -> None:
        self._blocks.reset()
        self._bank.reset()
        self._last = np.zeros(self._bank.width)  # the bank's outputs of the last complete block
        self.blocks = 0
        self.proba = np.asarray(self.model.prior, dtype=np.float64)

    @property
    def ready(self) -> bool:
        """True once a complete block has been scored."""
        return self.blocks > 0

    def update(self, rows: np.ndarray) -> np.ndarray:
        """Add raw rows (n, C) or one sample (C,); return the probabilities now.

        :raises ValueError: for rows of another width than the model's channels.
        """
        c = len(self.model.channels)
        rows = np.asarray(rows, dtype=np.float64)
        if rows.size == 0:  # nothing new (an empty stream's (0, 0) rows too)
            return self.proba
        if rows.ndim not in (1, 2) or rows.shape[-1] != c:
            raise ValueError(
                f"expected rows of shape ({c},) or (n, {c}) for the channels "
                f"{list(self.model.channels)}, got {np.shape(rows)}"
            )
        rows = rows.reshape(1, -1, c)
        for _, features in self._blocks.add(rows, np.array([rows.shape[1]]), np.zeros(1, int)):
            self._last = self._bank.push(features)[0]
            self.proba = self.model.forward(self.model.normalise(self._last[None]))[0]
            self.blocks += 1
        return self.proba

    def end(self) -> np.ndarray | None:
        """The end head's verdict (3,) on the stream seen so far as a complete recording
        (the prior before a complete block); None without an end head. Ask it once the
        recording has ended: a partial last block is not read, as in the batch path."""
        if self.model.end_head is None:
            return None
        return self.model.proba_end(self._last[None], np.array([self.blocks > 0]))[0]
