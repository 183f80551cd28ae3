"""Belief traces of many episodes as padded arrays, aligned with the environments' steps.

A stopping rule decides at the environment's steps (:data:`STRIDE` samples apart); after
``k`` waits an environment shows ``n_k = min(1 + STRIDE k, T)`` samples of an episode of
``T``, so the streaming model's belief there is the one after ``n_k // BLOCK`` complete
blocks. :func:`trace_arrays` lays the beliefs of a whole set of episodes out on that grid
(episodes x steps), with what an environment would report at each step: the elapsed
time, whether the first contact has been seen (:attr:`CollarScrewEnv.in_contact
<collar_gym.envs.collar_screw.CollarScrewEnv.in_contact>`'s rule) and whether it is the
recording's last sample. At that last step, where the model has an end head
(:meth:`StreamingBeliefModel.beliefs <classifiers.streaming.StreamingBeliefModel.beliefs>`),
the belief is the end head's verdict on the complete recording, in :attr:`TraceArrays.raw`
and, as it is (the calibration is the network's), in :attr:`TraceArrays.cal`. The rules
of :mod:`agents.stopping` are fitted and scored on these arrays; :mod:`agents.batched`
plays the same rules through the environments.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from agents.common.belief import apply_temperature
from classifiers.stream_features import BLOCK
from classifiers.streaming import StreamingBeliefModel, episode_streams
from collar_gym.data import Episode
from collar_gym.preprocessing import contact_time

#: Samples per decision step of every policy: one model block (0.3 s).
STRIDE = BLOCK


def step_samples(length: int, stride: int = STRIDE) -> np.ndarray:
    """Samples seen at each environment step of an episode of ``length`` samples."""
    n_steps = int(np.ceil((length - 1) / stride)) + 1
    return np.minimum(1 + stride * np.arange(n_steps), length)


@dataclass
class TraceArrays:
    """The beliefs of N episodes on the environments' step grid (padded to S steps).

    :param ids: (N,) episode ids.
    :param labels: (N,) true class indices.
    :param raw: (N, S, 3) the model's probabilities.
    :param cal: (N, S, 3) calibrated probabilities.
    :param times: (N, S) elapsed seconds of the newest sample.
    :param ready: (N, S) whether the first contact has been seen.
    :param last: (N,) the index of each episode's last step.
    :param duration: (N,) seconds of each recording.
    :param onset: (N,) jam onset in elapsed seconds (NaN: none or unknown).
    :param end: (N, 3) the end head's verdicts, the belief from each episode's last step on
        in ``raw`` and ``cal`` alike (None: no end head; the last step's belief is the
        network's, calibrated as every step's).
    """

    ids: list[str]
    labels: np.ndarray
    raw: np.ndarray
    cal: np.ndarray
    times: np.ndarray
    ready: np.ndarray
    last: np.ndarray
    duration: np.ndarray
    onset: np.ndarray
    end: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.ids)

    def subset(self, index: Sequence[int] | np.ndarray) -> TraceArrays:
        """The traces of some episodes (positions)."""
        i = np.asarray(index, dtype=np.int64)
        return TraceArrays(
            [self.ids[j] for j in i], self.labels[i], self.raw[i], self.cal[i], self.times[i],
            self.ready[i], self.last[i], self.duration[i], self.onset[i],
            None if self.end is None else self.end[i],
        )  # fmt: skip

    def recalibrate(self, temperature: float, bias: np.ndarray | None) -> TraceArrays:
        """The same traces with another calibration of :attr:`raw` (the end head's verdicts
        kept as they are)."""
        return replace(self, cal=_with_end(apply_temperature(self.raw, temperature, bias),
                                           self.last, self.end))  # fmt: skip

    def before_end(self) -> np.ndarray:
        """(N, S) the steps whose belief is the network's: up to the last step, or before it
        where the last step holds the end head's verdict."""
        steps = np.arange(self.raw.shape[1])[None, :]
        last = self.last[:, None]
        return steps <= last if self.end is None else steps < last


def _with_end(proba: np.ndarray, last: np.ndarray, end: np.ndarray | None) -> np.ndarray:
    """``proba`` (N, S, 3) with ``end`` (N, 3) from each episode's last step on (in place)."""
    if end is not None:
        after = np.arange(proba.shape[1])[None, :] >= last[:, None]
        proba[after] = np.repeat(end, after.sum(axis=1), axis=0)
    return proba


def trace_arrays(
    episodes: Sequence[Episode],
    blocks: Sequence[np.ndarray] | None = None,
    model: StreamingBeliefModel | None = None,
    temperature: float = 1.0,
    bias: np.ndarray | None = None,
    end: np.ndarray | None = None,
) -> TraceArrays:
    """Lay beliefs out on the step grid.

    :param episodes: the episodes.
    :param blocks: per episode, (blocks + 1, 3) beliefs (out-of-fold ones, say); None: ``model``'s.
    :param model: the streaming model that scores the episodes when ``blocks`` is None.
    :param temperature: the calibration's temperature.
    :param bias: the calibration's class logit offsets.
    :param end: with ``blocks``, the end head's (N, 3) verdicts (out-of-fold ones, say;
        None: none); else ``model``'s, if it has an end head.
    """
    episodes = list(episodes)
    if blocks is None:
        if model is None:
            raise ValueError("trace_arrays needs beliefs or a model to compute them")
        blocks, end = model.beliefs(episode_streams(episodes, model.channels))
    if len(blocks) != len(episodes):
        raise ValueError(f"{len(episodes)} episodes but {len(blocks)} belief arrays")
    for e, p in zip(episodes, blocks, strict=True):
        if np.shape(p) != (len(e) // BLOCK + 1, 3):
            raise ValueError(
                f"episode {e.id!r} of {len(e)} samples: expected beliefs of shape "
                f"({len(e) // BLOCK + 1}, 3), one row per complete block and the prior, "
                f"got {np.shape(p)}"
            )
    grids = [step_samples(len(e)) for e in episodes]
    n, s = len(episodes), max(len(g) for g in grids)
    raw = np.tile(np.full(3, 1 / 3), (n, s, 1))
    times = np.zeros((n, s))
    ready = np.zeros((n, s), bool)
    last = np.array([len(g) - 1 for g in grids])
    onset = np.full(n, np.nan)
    for i, (e, g, p) in enumerate(zip(episodes, grids, blocks, strict=True)):
        t0 = float(e.time[0])
        raw[i, : len(g)] = p[np.minimum(g // BLOCK, len(p) - 1)]
        raw[i, len(g) :] = raw[i, len(g) - 1]
        newest = e.time[g - 1]
        times[i, : len(g)] = newest - t0
        times[i, len(g) :] = times[i, len(g) - 1]
        contact = contact_time(e)
        ready[i, : len(g)] = True if contact is None else newest >= contact
        ready[i, len(g) :] = ready[i, len(g) - 1]
        at = e.since_start("jam_onset")
        onset[i] = np.nan if at is None else at
    if end is not None:
        if np.shape(end) != (n, 3):
            raise ValueError(f"expected end verdicts of shape ({n}, 3), got {np.shape(end)}")
        end = np.asarray(end, dtype=np.float64)
        _with_end(raw, last, end)
    return TraceArrays(
        [e.id for e in episodes], np.array([e.label for e in episodes]), raw,
        _with_end(apply_temperature(raw, temperature, bias), last, end), times, ready, last,
        np.array([e.duration for e in episodes]), onset, end,
    )  # fmt: skip


def concat_traces(parts: Sequence[TraceArrays]) -> TraceArrays:
    """Several sets' traces as one, padded to the longest grid as :func:`trace_arrays` pads
    (each episode's last step repeated)."""
    s = max(p.raw.shape[1] for p in parts)

    def stacked(name: str) -> np.ndarray:
        arrays = [getattr(p, name) for p in parts]
        return np.concatenate([
            np.pad(a, [(0, 0), (0, s - a.shape[1])] + [(0, 0)] * (a.ndim - 2), mode="edge")
            for a in arrays
        ])  # fmt: skip

    ends = {p.end is None for p in parts}
    if len(ends) > 1:
        raise ValueError("traces with and without the end head's verdicts cannot be joined")
    return TraceArrays(
        [i for p in parts for i in p.ids], np.concatenate([p.labels for p in parts]),
        stacked("raw"), stacked("cal"), stacked("times"), stacked("ready"),
        np.concatenate([p.last for p in parts]), np.concatenate([p.duration for p in parts]),
        np.concatenate([p.onset for p in parts]),
        None if parts[0].end is None else np.concatenate([p.end for p in parts]),
    )  # fmt: skip
