"""Peer early classifiers from aeon, scored with the environment's costs on the same episodes.

``ProbabilityThresholdEarlyClassifier`` and ``TEASER``, each over MiniRocket, see the same
inputs as the streaming model in the same 0.3 s blocks (the block means of every channel,
an (n, C, L) panel, shorter recordings held at their last block), with classification
points every :data:`POINT_EVERY` blocks. An episode's decision is its first safe
prediction (:meth:`update_predict` over growing prefixes), else the prediction on the whole
recording; it becomes a :class:`~agents.stopping.Scheduled` rule, so its costs are
computed as every other policy's. aeon is an optional extra (``collar-gym[peers]``):
:func:`available` says whether it is installed.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Sequence

import numpy as np

from agents.stopping import Scheduled
from classifiers.stream_features import BLOCK
from classifiers.streaming import episode_streams
from collar_gym.data import Episode

#: Blocks between two classification points (12 s; more points cost minutes per peer on 2 cores).
POINT_EVERY = 40
#: MiniRocket kernels (aeon's default is 10,000; fewer keep 2 cores within budget).
N_KERNELS = 500
PEERS: tuple[str, ...] = ("aeon_probability_threshold", "aeon_teaser")


def available() -> bool:
    """Whether aeon is installed (``pip install collar-gym[peers]``)."""
    return importlib.util.find_spec("aeon") is not None


def block_panel(episodes: Sequence[Episode], channels: Sequence[str], length: int) -> np.ndarray:
    """(n, C, length) block means of each episode, the last block held to ``length``."""
    out = np.zeros((len(episodes), len(channels), length))
    for i, s in enumerate(episode_streams(episodes, channels)):
        n = len(s) // BLOCK
        means = s[: n * BLOCK].reshape(n, BLOCK, -1).mean(axis=1)[:length]
        out[i, :, : len(means)] = means.T
        out[i, :, len(means) :] = means[-1][:, None]
    return out


def classification_points(length: int) -> list[int]:
    """Blocks at which the peers may decide: every :data:`POINT_EVERY`, and the whole length."""
    return [*range(POINT_EVERY, length, POINT_EVERY), length]


def _make(name: str, length: int, seed: int):
    from aeon.classification.convolution_based import MiniRocketClassifier
    from aeon.classification.early_classification import (
        TEASER,
        ProbabilityThresholdEarlyClassifier,
    )

    points = classification_points(length)
    estimator = MiniRocketClassifier(n_kernels=N_KERNELS, random_state=seed)
    if name == "aeon_teaser":
        return TEASER(estimator=estimator, classification_points=points, random_state=seed)
    return ProbabilityThresholdEarlyClassifier(
        estimator=estimator, classification_points=points, random_state=seed
    )


def fit_peer(name: str, train: Sequence[Episode], channels: Sequence[str], seed: int = 0):
    """A fitted peer and the panel length it was fitted for."""
    length = max(len(e) for e in train) // BLOCK
    clf = _make(name, length, seed)
    clf.fit(block_panel(train, channels, length), np.array([e.label for e in train]))
    return clf, length


def peer_rule(name: str, clf, length: int, episodes: Sequence[Episode], channels) -> Scheduled:
    """The peer's decisions on ``episodes`` as a rule (decision step = blocks seen)."""
    x = block_panel(episodes, channels, length)
    steps = np.full(len(episodes), -1)
    verdicts = np.zeros(len(episodes), np.int64)
    points = classification_points(length)
    rows = np.arange(len(episodes))
    y, safe = clf.predict(x[:, :, : points[0]])  # starts aeon's per-case state
    for j, point in enumerate(points):
        if j:  # aeon's update_predict takes the cases still undecided, in their order
            y, safe = clf.update_predict(x[rows, :, :point])
        new = np.asarray(safe, bool) | (point == length)
        steps[rows[new]], verdicts[rows[new]] = point, np.asarray(y, np.int64)[new]
        rows = np.flatnonzero(steps < 0)
        if not len(rows):
            break
    return Scheduled(steps=steps, verdicts=verdicts, name=name)
