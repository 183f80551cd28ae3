"""Speed-up of the study's search with 2 worker processes over 1, and the CPU use of each.

A fixed small study (MLP and CNN, original, F/T, 4 trials of 3 folds, 5 epochs, PAA to 50
segments, 100 k parameter budget) on the default simulated data, searched twice on fresh
journal files: by 1 worker process with all the cores' torch threads, then by 2 with half
each. Both start their processes and load the data the same way; the figure is the ratio
of the two wall times. The load average before and after says what else ran.

    python benchmarks/bench_workers.py [--workers 2] [--trials 4]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from classifiers.search import SearchSettings
from classifiers.workers import WorkerJob, available_cores, run_workers


def _load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--trials", type=int, default=4)
    args = parser.parse_args()
    settings = SearchSettings(folds=3, epochs=5, preprocessing={"segments": 50}, max_params=100_000)
    grid = (("mlp", "original", "ft"), ("cnn", "original", "ft"))
    print(f"{available_cores()} cores; load average (1, 5, 15 min) before: {_load()}")
    walls = {}
    for n in (1, args.workers):
        with tempfile.TemporaryDirectory() as tmp:
            job = WorkerJob(
                "default", grid, args.trials, settings, f"journal:{Path(tmp) / 'j.log'}", tmp
            )
            start = time.perf_counter()
            stats = run_workers(job, n, None, processes=True)
            walls[n] = time.perf_counter() - start
        print(f"{n} worker(s): {walls[n]:.1f} s wall")
        for s in stats:
            print(
                f"  w{s.index}: {s.threads} threads, {s.trials} trials, {s.cpu_seconds:.1f} CPU s in "
                f"{s.wall_seconds:.1f} s = {s.cpu_seconds / max(s.wall_seconds, 1e-9):.2f} cores"
            )
    print(f"load average after: {_load()}")
    print(
        f"speed-up {args.workers} workers / 1: {walls[1] / walls[args.workers]:.2f}x (goal >= 1.7x)"
    )


if __name__ == "__main__":
    main()
