"""A small learnable dataset for the study's tests: free air, contact, then class-shaped torque."""

from __future__ import annotations

import numpy as np

from collar_gym.data import CHANNELS, SAMPLE_PERIOD, Dataset, Episode

CONTACT = 30  # samples of free air before the collar touches the pin


def learnable_episode(episode_id: str, outcome: str, seed: int) -> Episode:
    """An episode whose torque and rotation after contact depend on its outcome, with noise."""
    rng = np.random.default_rng(seed)
    length = int(rng.integers(180, 221))
    signals = rng.normal(scale=0.05, size=(length, len(CHANNELS))).astype(np.float64)
    after = np.arange(length - CONTACT) / (length - CONTACT)
    fz, mz, rotz = (CHANNELS.index(c) for c in ("fz", "mz", "rotz"))
    signals[CONTACT:, fz] += -20.0 + rng.normal(scale=1.0, size=len(after))
    torque = {"mounted": 1.0 * after, "not_mounted": 0.2 * after, "jammed": 3.0 * np.sqrt(after)}[
        outcome
    ]
    turn = {
        "mounted": 300.0 * after,
        "not_mounted": 300.0 * after,
        "jammed": 120.0 * np.minimum(after, 0.4),
    }[outcome]
    signals[CONTACT:, mz] += torque * rng.uniform(0.7, 1.3) + rng.normal(
        scale=0.15, size=len(after)
    )
    signals[CONTACT:, rotz] += turn
    time = np.arange(length) * SAMPLE_PERIOD
    return Episode(
        id=episode_id, outcome=outcome, signals=signals.astype(np.float32), time=time, source="test"
    )


def learnable_dataset(counts: tuple[int, int, int] = (24, 10, 6), seed: int = 0) -> Dataset:
    """``counts`` mounted, not mounted and jammed episodes, interleaved."""
    outcomes = ["mounted"] * counts[0] + ["not_mounted"] * counts[1] + ["jammed"] * counts[2]
    order = np.random.default_rng(seed).permutation(len(outcomes))
    return Dataset(
        [learnable_episode(f"t{i:04d}", outcomes[j], seed * 1000 + i) for i, j in enumerate(order)]
    )
