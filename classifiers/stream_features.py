"""Causal features of a screwing stream, per block of samples, and their filter bank.

:func:`block_features` gives each block's per-channel statistics, :class:`ProcessFeatures`
what a process engineer reads off the stream, and :class:`FilterBank` summarises their
history; :mod:`classifiers.streaming`'s model reads the bank.

In the simulator-v2 physics a jam is the collar stuck on the pin (no advance while the
wrist keeps turning; the collar may slip in the gripper, so the torque can look like a
running one), and a good mount ends by seating against the structure and clamping (the
torque rises steeply, the advance stops late). :class:`ProcessFeatures` turns each block's
channel means into those quantities, with a few latched values (O(1) state per stream,
updated once per block, the same arithmetic for the batch, streaming and batched paths):

- torque (``mz``, both input sets): its change since the first block and per block, whether
  it has risen by :data:`RISE` N m above the first block's (latched), the time since that
  rise and the time of the rise (the elapsed time until it happens);
- kinematics (``z`` and ``rotz``, the ``ft+kin`` set): the forward rotation since the
  turning minimum (the backspin's end), the axial advance since then, the advance per
  degree over the last ~3 s (exponential averages), the rotation since the advance last
  grew by :data:`ADVANCE_STEP`, ``z`` relative to where the rotation began (the contact
  height), the forward rotation and advance at the torque rise (latched), and the advance,
  the rotation and the advance per degree over the :data:`BEFORE_RISE` blocks up to the
  torque rise (0 before it, latched at it): a good mount stops advancing when it seats,
  before its torque rises, where a jam binds while it still advances a pitch per turn.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import numpy as np

from classifiers.random_convolutions import ConvolutionState, RandomConvolutions, in_groups

#: N m above the first block's ``mz`` that counts as the torque rise (seating or binding).
RISE = 0.3
#: mm the advance must grow by to count as still advancing.
ADVANCE_STEP = 0.002
#: Degrees of ``rotz`` within which the turning minimum (and the contact height) still move.
ROT_TOLERANCE = 0.05
#: Blocks of the advance-per-degree averages (3 s).
RATE_TAU = 10.0
#: Blocks (0.6 s) up to the torque rise whose advance and rotation are latched at the rise.
BEFORE_RISE = 2
#: Feature names, torque part and kinematic part.
TORQUE_NAMES = ("torque_change", "torque_step", "risen", "since_rise", "rise_time")
KINEMATIC_NAMES = (
    "forward_rotation", "advance", "rotation_step", "advance_step", "advance_per_degree",
    "rotation_since_advance", "height_from_contact", "rotation_at_rise", "advance_at_rise",
    "advance_before_rise", "rotation_before_rise", "advance_per_degree_before_rise",
)  # fmt: skip


#: Samples per model step: 25 x 12 ms = 0.3 s.
BLOCK = 25
#: Features per channel and block: mean, standard deviation, mean minus the first block's.
FEATURES_PER_CHANNEL = 3


def block_features(signals: np.ndarray, block: int = BLOCK) -> np.ndarray:
    """Causal features (n_blocks, 3 C) of the complete blocks of a (T, C) stream.

    Block ``k`` uses samples ``[k * block, (k + 1) * block)`` only (and block 0's mean).
    :class:`BlockStream` gives the same features, to the bit, as the samples arrive.

    :param signals: (T, C) samples, any float dtype and memory layout.
    :param block: samples per block.
    :raises ValueError: for a stream that is not (T, C).
    """
    if np.ndim(signals) != 2:
        raise ValueError(f"expected a (T, C) stream, got shape {np.shape(signals)}")
    # column-major (what episode_streams gives): each block's samples of a channel lie
    # side by side, as BlockStream keeps them, so both sum them in the same order
    signals = np.asfortranarray(signals, dtype=np.float64)
    n = len(signals) // block
    c = signals.shape[1]
    if n == 0:
        return np.zeros((0, FEATURES_PER_CHANNEL * c))
    mean, std = _moments(signals[: n * block].reshape(n, block, c))
    return np.concatenate([mean, std, mean - mean[:1]], axis=1)


def _moments(blocks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each block's per-channel mean and standard deviation (m, C) of (m, block, C) samples.

    NumPy sums a contiguous run pairwise and a strided one in sequence, so the callers lay
    the samples axis contiguous: the same bits for a block in the batch and online paths.
    """
    mean = blocks.mean(axis=1)
    std = np.sqrt(np.maximum((blocks**2).mean(axis=1) - mean**2, 0.0))
    return mean, std


class BlockStream:
    """:func:`block_features` of ``n_streams`` streams as their samples arrive.

    Each stream keeps the samples of its block still filling (O(:data:`BLOCK` C) state, so
    O(1) work per sample) and its first block's means; a block's features are computed once
    it completes, as :func:`block_features` computes them (equal bits, tested).

    :param n_streams: streams side by side.
    :param n_channels: C.
    """

    def __init__(self, n_streams: int, n_channels: int) -> None:
        self.n_channels = n_channels
        # (stream, channel, sample): a block's samples of a channel contiguous (see _moments)
        self.samples = np.zeros((n_streams, n_channels, BLOCK))
        self.filled = np.zeros(n_streams, np.int64)
        self.blocks = np.zeros(n_streams, np.int64)
        self.first = np.zeros((n_streams, n_channels))

    def reset(self, rows: np.ndarray | slice = slice(None)) -> None:
        """Forget the samples of some streams (all by default): new streams start there."""
        self.filled[rows] = 0
        self.blocks[rows] = 0

    def add(
        self, values: np.ndarray, counts: np.ndarray, rows: np.ndarray
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """Take new samples of some streams; return the blocks they complete.

        :param values: (m, W, C) for each of ``rows``, a window whose last ``counts[i]``
            samples are new (oldest first).
        :param counts: (m,) new samples per row, at most W.
        :param rows: (m,) the streams' indices.
        :return: per round, in order, the streams that completed a block in it and those
            blocks' features (r, 3 C); a stream completes at most one block per round, so
            pushing the rounds in order keeps each stream's blocks in order.
        :raises ValueError: for values of another width, or counts beyond the window.
        """
        values = np.asarray(values, dtype=np.float64)
        rows, counts = np.asarray(rows, np.int64), np.asarray(counts, np.int64)
        if values.ndim != 3 or values.shape[2] != self.n_channels:
            raise ValueError(
                f"expected windows of shape (m, W, {self.n_channels}), got {values.shape}"
            )
        window = values.shape[1]
        if counts.shape != rows.shape or len(rows) != len(values) or np.any(counts > window):
            raise ValueError(
                f"expected one count per row, each at most the window's {window} samples; "
                f"got {len(rows)} rows, {len(values)} windows, counts {counts.tolist()}"
            )
        nxt = window - counts  # each row's next new sample in its window
        lanes = np.arange(BLOCK)
        out = []
        while True:
            filled = self.filled[rows]
            take = np.minimum(BLOCK - filled, window - nxt)
            if not take.any():
                return out
            r, j = np.nonzero(lanes < take[:, None])
            self.samples[rows[r], :, filled[r] + j] = values[r, nxt[r] + j]
            nxt += take
            self.filled[rows] = filled + take
            full = rows[filled + take == BLOCK]
            if len(full):
                out.append((full, self._complete(full)))

    def _complete(self, rows: np.ndarray) -> np.ndarray:
        """The features (r, 3 C) of the complete blocks of ``rows``; they start new ones."""
        mean, std = _moments(self.samples[rows].transpose(0, 2, 1))
        starts = rows[self.blocks[rows] == 0]
        self.first[starts] = mean[self.blocks[rows] == 0]
        self.blocks[rows] += 1
        self.filled[rows] = 0
        return np.concatenate([mean, std, mean - self.first[rows]], axis=1)


def relative_means(features: np.ndarray) -> np.ndarray:
    """The (..., C) block means minus the first block's, of :func:`block_features`' (..., 3 C)."""
    return features[..., 2 * (features.shape[-1] // FEATURES_PER_CHANNEL) :]


#: Time constants (in blocks: 1, 3 and 10 s) of the causal exponential filters.
TIMESCALES: tuple[float, ...] = (3.33, 10.0, 33.3)
_TAUS = np.array(TIMESCALES)[:, None]  # (filters, 1): one update of every filter at once
#: Blocks by which the elapsed-time input is divided (200 blocks = 60 s).
TIME_SCALE = 200.0
#: What the network reads of the bank (:meth:`FilterBank.columns`). ``"process"`` is the
#: default: on the simulator-v2 data, trained on the training split and scored on the fresh
#: set, the network reading ``"all"`` overfitted (its log loss at the recording's end, 1.31
#: for ``ft+kin``, grew with more epochs) where the process part generalised (0.67); measured
#: before the inputs were clipped (:class:`~classifiers.streaming.TrainSettings`).
BANK_FEATURES = ("process", "all")


class ProcessFeatures:
    """The process features of ``n_streams`` streams, one update per block (see the module).

    :param channels: the streams' channel names (in the block features' order).
    :param n_streams: streams side by side.
    """

    def __init__(self, channels: Sequence[str], n_streams: int = 1) -> None:
        channels = tuple(channels)
        self.c = len(channels)
        self.mz = channels.index("mz") if "mz" in channels else None
        self.kin = "z" in channels and "rotz" in channels
        self.z = channels.index("z") if self.kin else None
        self.rot = channels.index("rotz") if self.kin else None
        self.names = (TORQUE_NAMES if self.mz is not None else ()) + (
            KINEMATIC_NAMES if self.kin else ()
        )
        self.n_features = len(self.names)
        n = n_streams
        self.k = np.zeros(n)
        self.prev = np.zeros((n, self.c))
        self.risen = np.zeros(n, bool)
        self.rise_k = np.zeros(n)
        self.rot_min = np.zeros(n)
        self.z_ref = np.zeros(n)
        self.adv_max = np.zeros(n)
        self.fwd_at_adv = np.zeros(n)
        self.z_contact = np.zeros(n)
        self.ema_adv = np.zeros(n)
        self.ema_rot = np.zeros(n)
        self.rot_at_rise = np.zeros(n)
        self.adv_at_rise = np.zeros(n)
        self.back = np.zeros((n, BEFORE_RISE, 2))  # (z, rotz) of the last blocks, oldest first
        self.adv_before = np.zeros(n)
        self.rot_before = np.zeros(n)

    def reset(self, rows: np.ndarray | slice = slice(None)) -> None:
        """Forget the history of some streams (all by default)."""
        for value in vars(self).values():
            if isinstance(value, np.ndarray):
                value[rows] = 0

    def push(self, mean: np.ndarray, first: np.ndarray, rows: np.ndarray | slice) -> np.ndarray:
        """The features (m, :attr:`n_features`) of the next block of ``rows``, given its
        channel means ``mean`` (m, C) and the first block's means ``first`` (m, C)."""
        k = self.k[rows]
        fresh = k == 0
        prev = np.where(fresh[:, None], mean, self.prev[rows])
        out = []
        if self.mz is not None:
            torque = mean[:, self.mz] - first[:, self.mz]
            rising = ~self.risen[rows] & (torque > RISE)
            risen = self.risen[rows] | rising
            rise_k = np.where(rising, k, self.rise_k[rows])
            self.risen[rows], self.rise_k[rows] = risen, rise_k
            out += [
                torque, mean[:, self.mz] - prev[:, self.mz], risen.astype(float),
                np.where(risen, k - rise_k, 0.0) / TIME_SCALE,
                np.where(risen, rise_k, k) / TIME_SCALE,
            ]  # fmt: skip
        else:
            rising = np.zeros(len(k), bool)
        if self.kin:
            z, rot = mean[:, self.z], mean[:, self.rot]
            turning_back = fresh | (rot <= self.rot_min[rows] + ROT_TOLERANCE)
            rot_min = np.where(fresh, rot, np.minimum(self.rot_min[rows], rot))
            z_ref = np.where(turning_back, z, self.z_ref[rows])
            forward = rot - rot_min
            advance = z_ref - z
            adv_max = np.where(turning_back, 0.0, self.adv_max[rows])
            grew = advance > adv_max + ADVANCE_STEP
            adv_max = np.where(grew, advance, adv_max)
            fwd_at_adv = np.where(turning_back, 0.0, np.where(grew, forward, self.fwd_at_adv[rows]))
            unturned = fresh | (np.abs(rot - first[:, self.rot]) < 1.0)
            z_contact = np.where(unturned, z, self.z_contact[rows])
            rot_step, adv_step = rot - prev[:, self.rot], prev[:, self.z] - z
            ema_rot = np.where(
                fresh, 0.0, self.ema_rot[rows] + (rot_step - self.ema_rot[rows]) / RATE_TAU
            )
            ema_adv = np.where(
                fresh, 0.0, self.ema_adv[rows] + (adv_step - self.ema_adv[rows]) / RATE_TAU
            )
            risen_before = self.risen[rows] & ~rising if self.mz is not None else rising
            rot_at_rise = np.where(risen_before, self.rot_at_rise[rows], forward)
            adv_at_rise = np.where(risen_before, self.adv_at_rise[rows], advance)
            now = np.stack([z, rot], axis=1)
            back = np.where(fresh[:, None, None], now[:, None, :], self.back[rows])
            # 0 until the rise: before it the approach's moves would swamp the scale of these
            adv_before = np.where(risen_before, self.adv_before[rows],
                                  np.where(rising, back[:, 0, 0] - z, 0.0))  # fmt: skip
            rot_before = np.where(risen_before, self.rot_before[rows],
                                  np.where(rising, rot - back[:, 0, 1], 0.0))  # fmt: skip
            self.back[rows] = np.concatenate([back[:, 1:], now[:, None, :]], axis=1)
            self.adv_before[rows], self.rot_before[rows] = adv_before, rot_before
            self.rot_min[rows], self.z_ref[rows], self.adv_max[rows] = rot_min, z_ref, adv_max
            self.fwd_at_adv[rows], self.z_contact[rows] = fwd_at_adv, z_contact
            self.ema_rot[rows], self.ema_adv[rows] = ema_rot, ema_adv
            self.rot_at_rise[rows], self.adv_at_rise[rows] = rot_at_rise, adv_at_rise
            out += [
                forward, advance, rot_step, adv_step,
                ema_adv / np.maximum(np.abs(ema_rot), 0.5),
                forward - fwd_at_adv, z - z_contact, rot_at_rise, adv_at_rise,
                adv_before, rot_before, adv_before / np.maximum(np.abs(rot_before), 0.5),
            ]  # fmt: skip
        self.prev[rows] = mean
        self.k[rows] = k + 1
        return np.stack(out, axis=1) if out else np.zeros((len(k), 0))


class FilterBank:
    """Causal temporal filters of the block features of ``n`` streams, O(1) per block.

    For block features ``f_k`` (mean, standard deviation, mean minus the first block's,
    per channel) and the block's process features ``p_k``
    (:class:`ProcessFeatures`), ``g_k = [f_k, p_k]``, the
    bank outputs ``[g_k, e_1, e_2, e_3, max_k, min_k, k / TIME_SCALE]``: exponential moving
    averages ``e_j = e_j + (g_k - e_j) / tau_j`` (temporal convolutions with exponential
    kernels of :data:`TIMESCALES`, started at ``g_0``), and the running maximum and minimum
    since the first block; with ``convolutions``, then their PPVs
    (:class:`~classifiers.random_convolutions.ConvolutionState`). The same arithmetic
    serves the batch (:func:`filter_bank`), the streaming and the batched (many
    environments) paths.

    :param channels: the streams' channel names.
    :param n_streams: streams filtered side by side.
    :param convolutions: fitted random convolutions of the block means, or None.
    """

    def __init__(
        self,
        channels: Sequence[str],
        n_streams: int = 1,
        convolutions: RandomConvolutions | None = None,
    ) -> None:
        self.channels = tuple(channels)
        self.process = ProcessFeatures(self.channels, n_streams)
        self.n_features = FEATURES_PER_CHANNEL * len(self.channels) + self.process.n_features
        self.k = np.zeros(n_streams)
        self.ema = np.zeros((n_streams, len(TIMESCALES), self.n_features))
        self.high = np.full((n_streams, self.n_features), -np.inf)
        self.low = np.full((n_streams, self.n_features), np.inf)
        self.convolutions = (
            None if convolutions is None else ConvolutionState(convolutions, n_streams)
        )

    @property
    def width(self) -> int:
        """Outputs per block."""
        return self._filtered_width + self._n_kernels

    @property
    def _filtered_width(self) -> int:
        return self.n_features * (3 + len(TIMESCALES)) + 1

    @property
    def _n_kernels(self) -> int:
        return 0 if self.convolutions is None else self.convolutions.convolutions.n_kernels

    def columns(self, features: str) -> np.ndarray:
        """Indices of the outputs a model reads: ``"all"``, or ``"process"`` (the process
        features, their filters and extremes, the time and the convolutions' PPVs: see
        :data:`BANK_FEATURES`)."""
        if features not in BANK_FEATURES:
            raise ValueError(f"unknown features {features!r}: expected one of {BANK_FEATURES}")
        if features == "all":
            return np.arange(self.width)
        first = self.n_features - self.process.n_features
        groups = [np.arange(j * self.n_features + first, (j + 1) * self.n_features)
                  for j in range(3 + len(TIMESCALES))]  # fmt: skip
        return np.concatenate(groups + [np.arange(self._filtered_width - 1, self.width)])

    def column(self, name: str) -> int:
        """The output index of the current block's process feature ``name``."""
        return self.n_features - self.process.n_features + self.process.names.index(name)

    def reset(self, rows: np.ndarray | slice = slice(None)) -> None:
        """Forget the history of some streams (all by default)."""
        self.k[rows] = 0
        self.ema[rows] = 0.0
        self.high[rows] = -np.inf
        self.low[rows] = np.inf
        self.process.reset(rows)
        if self.convolutions is not None:
            self.convolutions.reset(rows)

    def push(self, f: np.ndarray, rows: np.ndarray | slice = slice(None)) -> np.ndarray:
        """The bank's outputs (m, D) for the next block's features ``f`` (m, 3 C) of ``rows``."""
        c = len(self.channels)
        mean, relative = f[:, :c], relative_means(f)
        f = np.concatenate([f, self.process.push(mean, mean - relative, rows)], axis=1)
        fresh = self.k[rows] == 0
        ema = self.ema[rows]
        ema[fresh] = f[fresh, None, :]
        old = ~fresh
        ema[old] += (f[old, None, :] - ema[old]) / _TAUS
        self.ema[rows] = ema
        self.high[rows] = np.maximum(self.high[rows], f)
        self.low[rows] = np.minimum(self.low[rows], f)
        self.k[rows] += 1
        parts = [f, ema.reshape(len(f), -1), self.high[rows], self.low[rows],
                 self.k[rows][:, None] / TIME_SCALE]  # fmt: skip
        if self.convolutions is not None:
            parts.append(self.convolutions.push(relative, rows))
        return np.concatenate(parts, axis=1)


def filter_bank_outputs(
    features: Sequence[np.ndarray],
    channels: Sequence[str],
    convolutions: RandomConvolutions | None = None,
) -> Iterator[np.ndarray]:
    """:class:`FilterBank`'s outputs (n_blocks_i, D) for every block of each stream's
    (n_blocks_i, 3 C) features, stream by stream, the streams filtered side by side (one
    update per block index) a group at a time (:func:`~classifiers.random_convolutions.in_groups`)."""
    width = FilterBank(channels, 0, convolutions).width
    make = lambda n: FilterBank(channels, n, convolutions).push  # noqa: E731
    return in_groups(make, features, width)


def filter_bank(
    features: Sequence[np.ndarray],
    channels: Sequence[str],
    convolutions: RandomConvolutions | None = None,
) -> list[np.ndarray]:
    """:func:`filter_bank_outputs` as a list."""
    return list(filter_bank_outputs(features, channels, convolutions))
