"""Load time of a dataset the size of the public one: CSV parsing versus the binary cache.

Writes 479 synthetic episodes of about 5000 rows (19 columns) with the project's writer to a
temporary folder, then measures the first load (CSV parsing, building the cache) and the
cached load (memory-mapped; the first in a process checks every episode's checksum, later
ones only the cheap checks), in the same run. Goal: cached load under 1 s, checksums included.

    python benchmarks/bench_load.py [--episodes 479] [--rows 5000]
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np
from arguments import at_least, goal, parser_for  # beside this script
from rich.progress import track

from collar_gym.data import CHANNELS, CLASSES, Episode, load_dataset, write_dataset
from collar_gym.data.cache import forget_checks
from collar_gym.paths import CACHE_ENV


def synthetic(n: int, rows: int, seed: int = 0) -> list[Episode]:
    """Episodes with the public dataset's class shares and lengths of rows ± 10 %."""
    rng = np.random.default_rng(seed)
    outcomes = rng.choice(CLASSES, size=n, p=[0.639, 0.234, 0.127])
    episodes = []
    for i in track(range(n), description="making episodes"):
        length = int(rows * rng.uniform(0.9, 1.1))
        signals = np.cumsum(rng.normal(size=(length, len(CHANNELS))), axis=0).astype(np.float32)
        episodes.append(Episode(f"x{i:07d}", outcomes[i], signals, np.arange(length) * 0.012))
    return episodes


def timed(label: str, fn):
    start = time.perf_counter()
    result = fn()
    seconds = time.perf_counter() - start
    print(f"{label:<48} {seconds:8.3f} s")
    return result, seconds


def main() -> None:
    parser = parser_for(__doc__)
    parser.add_argument("--episodes", type=at_least(1), default=479, help="synthetic episodes")
    parser.add_argument("--rows", type=at_least(2), default=5000, help="mean rows an episode")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench_load_") as tmp:
        os.environ[CACHE_ENV] = str(Path(tmp) / "cache")  # never the user's cache
        episodes = synthetic(args.episodes, args.rows)
        root = Path(tmp) / "ds"
        timed("write (CSV)", lambda: write_dataset(episodes, root))
        size = sum(p.stat().st_size for p in (root / "data").iterdir()) / 1e6
        rows = sum(len(e) for e in episodes)
        print(f"{len(episodes)} episodes, {rows} rows, {size:.0f} MB of CSV")
        _, parse = timed("load, no cache (CSV parse)", lambda: load_dataset(root, cache=False))
        _, first = timed("first load (CSV parse + cache build)", lambda: load_dataset(root))
        forget_checks()  # as in a new process
        ds, cached = timed(
            "cached load, checksums checked (1st in process)", lambda: load_dataset(root)
        )
        _, unchecked = timed("cached load, checked already", lambda: load_dataset(root))
        _, touched = timed(
            "cached load + reading every sample",
            lambda: float(sum(e.signals.sum() for e in load_dataset(root))),
        )
        assert len(ds) == len(episodes) and np.array_equal(ds[-1].signals, episodes[-1].signals)
        print(
            f"first / cached load: {first / cached:.0f}x faster cached; parse-only / cached: {parse / cached:.0f}x"
        )
        print(
            f"checksum cost: first cached load / later cached load = {cached / unchecked:.1f}x "
            f"(+{cached - unchecked:.3f} s for {rows * 81 / 1e6:.0f} MB of rows)"
        )
        print(goal("cached load, checksums checked", cached, "<", 1.0, " s"))


if __name__ == "__main__":
    main()
