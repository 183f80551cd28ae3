"""Episodes whose first contact we place: free air, then the pin pushing back (no tests here)."""

from __future__ import annotations

import numpy as np

from collar_gym.data import CHANNELS, SAMPLE_PERIOD, Dataset, Episode

FORCE = [CHANNELS.index(c) for c in ("fx", "fy", "fz")]


def contact_episode(
    episode_id: str = "c0",
    outcome: str = "mounted",
    contact: int | None = 60,
    length: int = 400,
    seed: int = 0,
    noise: float = 0.1,
    push: float = 25.0,
) -> Episode:
    """Free air (sensor bias + noise) until ``contact``, then a force ramp to ``push`` N.

    ``contact=None`` gives an episode that never touches the pin.
    """
    rng = np.random.default_rng(seed)
    signals = np.cumsum(rng.normal(scale=0.05, size=(length, len(CHANNELS))), axis=0)
    signals[:, FORCE] = np.array([0.8, -0.4, -6.0]) + rng.normal(scale=noise, size=(length, 3))
    if contact is not None:
        ramp = np.minimum(np.arange(length - contact) / 10.0 + 0.5, 1.0) * push
        signals[contact:, FORCE[2]] -= ramp  # the pin pushes back along the axis
        signals[contact:, FORCE[0]] += 0.2 * ramp  # and a little laterally
    time = np.arange(length) * SAMPLE_PERIOD
    phases = np.zeros(length, dtype=np.int8)
    phases[length // 2 :] = 2
    events = {} if contact is None else {"first_contact": float(time[contact])}
    return Episode(
        id=episode_id, outcome=outcome, signals=signals.astype(np.float32), time=time,
        phases=phases, events=events, source="test",
    )  # fmt: skip


OUTCOMES = ["mounted"] * 12 + ["not_mounted"] * 6 + ["jammed"] * 6


def contact_dataset(n: int = len(OUTCOMES), prefix: str = "p") -> Dataset:
    return Dataset(
        [
            contact_episode(
                f"{prefix}{i:03d}", o, contact=40 + 7 * (i % 5), length=330 + 13 * (i % 4), seed=i
            )
            for i, o in enumerate(OUTCOMES[:n])
        ]
    )
