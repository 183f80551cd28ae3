"""Shared fixtures: small datasets that the tests write themselves."""

from __future__ import annotations

import numpy as np
import pytest

from collar_gym.data import CHANNELS, SAMPLE_PERIOD, Dataset, Episode
from collar_gym.paths import CACHE_ENV
from tests.postgres import postgres  # noqa: F401  (a throwaway PostgreSQL server)


@pytest.fixture(autouse=True, scope="session")
def _temporary_cache(tmp_path_factory):
    """Every cache the suite writes goes to one temporary folder, never the user's.

    Session-scoped, so what is expensive to build there (the default simulated dataset)
    is built at most once per run; tests that need a cache of their own still set one.
    Subprocesses inherit it through the environment. Stable-Baselines3's logger, which
    makes a folder in the system's temporary directory for a model without a log folder,
    makes it there too (``SB3_LOGDIR``).
    """
    folder = tmp_path_factory.mktemp("collar-gym-cache")
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv(CACHE_ENV, str(folder))
        patch.setenv("SB3_LOGDIR", str(folder / "sb3-logs"))
        yield folder


def make_episode(
    episode_id: str, outcome: str, length: int = 200, seed: int = 0, source: str = "real"
) -> Episode:
    """A synthetic episode with smooth random signals and all three phases."""
    rng = np.random.default_rng(seed)
    signals = np.cumsum(rng.normal(size=(length, len(CHANNELS))), axis=0).astype(np.float32)
    time = np.arange(length) * SAMPLE_PERIOD
    phases = np.repeat(
        np.arange(3, dtype=np.int8), [length // 3, length // 3, length - 2 * (length // 3)]
    )
    return Episode(
        id=episode_id, outcome=outcome, signals=signals, time=time, phases=phases,
        events={"first_contact": float(time[10])}, source=source,
    )  # fmt: skip


@pytest.fixture
def small_dataset() -> Dataset:
    """30 episodes: 18 mounted, 8 not mounted, 4 jammed, of lengths 150 to 250."""
    outcomes = ["mounted"] * 18 + ["not_mounted"] * 8 + ["jammed"] * 4
    return Dataset(
        [
            make_episode(f"x{i:04d}", o, length=150 + 100 * (i % 3) // 2, seed=i)
            for i, o in enumerate(outcomes)
        ]
    )


def pytest_terminal_summary(terminalreporter) -> None:
    """Print the figures tests recorded with ``record_property`` (e.g. a study's accuracy)."""
    lines = [
        f"{report.nodeid}: {name} = {value:.3f}"
        if isinstance(value, float)
        else f"{report.nodeid}: {name} = {value}"
        for report in terminalreporter.stats.get("passed", [])
        for name, value in report.user_properties
    ]
    if lines:
        terminalreporter.section("recorded figures")
        for line in lines:
            terminalreporter.write_line(line)
