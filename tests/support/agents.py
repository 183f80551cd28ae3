"""Support for the agents tests (no tests here): hand-made episodes with known decisions.

Each episode holds ``fx = 0`` until sample :data:`REVEAL`, then a level that gives its
class away: +20 mounted, -50 not mounted, +50 jammed (the jam's onset at the reveal).
:class:`LevelScorer` reads the newest ``fx`` and returns a vague belief before the reveal,
a confident one after, so a policy's right decision and its time can be worked out by hand.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from collar_gym.data import CHANNELS, SAMPLE_PERIOD, Dataset, Episode

LENGTH = 300
REVEAL = 100
STRIDE = 10
WINDOW = 16
LEVELS = {"mounted": 20.0, "not_mounted": -50.0, "jammed": 50.0}
VAGUE = np.array([0.6, 0.25, 0.15])
CONFIDENT = {
    "mounted": np.array([0.995, 0.003, 0.002]),
    "not_mounted": np.array([0.003, 0.995, 0.002]),
    "jammed": np.array([0.003, 0.002, 0.995]),
}


def level_episode(episode_id: str, outcome: str, seed: int = 0) -> Episode:
    rng = np.random.default_rng(seed)
    signals = rng.normal(scale=0.1, size=(LENGTH, len(CHANNELS))).astype(np.float32)
    signals[:, CHANNELS.index("fx")] = 0.0
    signals[REVEAL:, CHANNELS.index("fx")] = LEVELS[outcome]
    time = np.arange(LENGTH) * SAMPLE_PERIOD
    events = {"jam_onset": float(time[REVEAL])} if outcome == "jammed" else {}
    return Episode(id=episode_id, outcome=outcome, signals=signals, time=time, events=events)


def level_dataset(per_class: int = 4) -> Dataset:
    outcomes = [o for o in LEVELS for _ in range(per_class)]
    return Dataset([level_episode(f"e{i:03d}", o, seed=i) for i, o in enumerate(outcomes)])


class LevelScorer:
    """Reads the newest raw ``fx`` (the first "ft" channel)."""

    def __init__(self) -> None:
        self.calls = 0

    def reset(self) -> None:
        self.last = 0.0

    @property
    def ready(self) -> bool:
        """Evidence only once the level has been revealed (like OnlineScorer's contact)."""
        return abs(self.last) > 5.0

    def update(self, rows: np.ndarray) -> np.ndarray:
        self.calls += 1
        if len(rows):
            self.last = float(rows[-1, 0])
        for name, level in LEVELS.items():
            if abs(self.last - level) < 5:
                return CONFIDENT[name]
        return VAGUE


def level_env(dataset: Dataset | None = None):
    return gym.make(
        "CollarScrew-v0",
        dataset=dataset or level_dataset(),
        split="all",
        stride=STRIDE,
        window=WINDOW,
    )


def reveal_step_time(k: int = 1) -> float:
    """Decision time of a policy that commits at the k-th step showing the reveal."""
    seen = 1 + STRIDE * (int(np.ceil((REVEAL + 1 - 1) / STRIDE)) + k - 1)
    return (seen - 1) * SAMPLE_PERIOD
