"""A small trained artifact on episodes with class-dependent force and torque (no tests here)."""

from __future__ import annotations

import numpy as np
import torch

from classifiers.artifacts import Artifact, train_artifact
from classifiers.estimator import TimeSeriesClassifier
from collar_gym.data import CHANNELS, CLASSES, SAMPLE_PERIOD, Dataset, Episode
from collar_gym.preprocessing.pipeline import Pipeline

torch.set_num_threads(1)  # small models: threads cost more than they give on a shared machine


def contact_episode(
    episode_id: str, outcome: str, length: int = 160, seed: int = 0, contact: int = 40
) -> Episode:
    """Free air (sensor noise) until ``contact``, then a class-dependent axial force and torque."""
    rng = np.random.default_rng(seed)
    code = CLASSES.index(outcome)
    s = rng.normal(scale=0.05, size=(length, len(CHANNELS)))
    n = length - contact
    s[contact:] += np.cumsum(rng.normal(scale=0.5, size=(n, len(CHANNELS))), axis=0)
    s[contact:, CHANNELS.index("fz")] += 10 + 0.05 * np.arange(n) * (1 + code)
    s[contact:, CHANNELS.index("mz")] += 0.03 * np.arange(n) * code
    time = np.arange(length) * SAMPLE_PERIOD
    return Episode(id=episode_id, outcome=outcome, signals=s.astype(np.float32), time=time)


def contact_dataset(
    counts: tuple[int, int, int] = (20, 12, 8), lengths: tuple[int, ...] = (150, 170, 190)
) -> Dataset:
    outcomes = [c for c, n in zip(CLASSES, counts, strict=True) for _ in range(n)]
    return Dataset(
        [
            contact_episode(f"e{i:03d}", o, lengths[i % len(lengths)], i)
            for i, o in enumerate(outcomes)
        ]
    )


def small_artifact(
    model: str = "cnn", epochs: int = 3, sync: bool = True, channels: str = "ft+rot", **kwargs
) -> tuple[Artifact, Dataset]:
    """A classifier trained on :func:`contact_dataset` behind a 96-sample, 16-segment pipeline."""
    data = contact_dataset()
    pipe = Pipeline(channels=channels, sync=sync, length=96, segments=16, clean=False)
    clf = TimeSeriesClassifier(
        model, epochs=epochs, prefix_augmentation=0.5, seed=0, device="cpu", **kwargs
    )
    return train_artifact(data, clf, pipe, meta={"source": "test"}), data
