"""Speed-up of the study's search with 2 worker processes over 1, and the CPU use of each.

A fixed small study (MLP and CNN, original, F/T, 8 trials of 3 folds, 5 epochs, PAA to 50
segments, 100 k parameter budget) on the default simulated data, searched on fresh journal
files, as ``collar-screw study`` runs them: by 1 worker in this process with all the cores'
torch threads (``--workers 1``), by 2 worker processes with half each (forked: one thread
each, :func:`classifiers.workers.start_method`), and by 1 forked one-thread worker process
(the per-process reference: what 2 one-thread workers should double). Each loads the data
itself; the figures are ratios of the wall times. The load average before and after says
what else ran.

The machine's own ceiling is measured in the same run: a fixed one-thread torch workload
(matrix products of the size a fold's layers multiply) timed alone and in N processes at
once. N processes can speed the study up by at most N x (alone / together); on a virtual
machine whose cores share a physical one, that is well under N.

    python benchmarks/bench_workers.py [--workers 2] [--trials 8]
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import tempfile
import time
from pathlib import Path

import torch
from arguments import at_least  # beside this script

from classifiers.placement import available_cores
from classifiers.search import SearchSettings
from classifiers.workers import WorkerJob, run_workers


def _load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def _matmuls(_: int) -> float:
    """Wall seconds of a fixed one-thread torch workload."""
    torch.set_num_threads(1)
    a = torch.randn(256, 256, generator=torch.Generator().manual_seed(0))
    start = time.perf_counter()
    for _ in range(4000):
        a @ a
    return time.perf_counter() - start


def ceiling(n: int, repeats: int = 3) -> float:
    """The most n processes can speed up a one-thread torch job here: n x alone / together.

    Each timing is the best of ``repeats``, so a burst of other load counts once at most.
    """
    with multiprocessing.get_context("spawn").Pool(n) as pool:
        pool.map(_matmuls, range(n))  # start and warm every process first
        alone = min(pool.apply(_matmuls, (0,)) for _ in range(repeats))
        together = min(max(pool.map(_matmuls, range(n))) for _ in range(repeats))
    return n * alone / together


def main() -> None:
    parser = argparse.ArgumentParser(description=" ".join(__doc__.split("\n\n")[0].split()))
    parser.add_argument("--workers", type=at_least(2), default=2)
    parser.add_argument("--trials", type=at_least(1), default=8)
    args = parser.parse_args()
    if args.workers < 2 or args.trials < 1:
        parser.error(
            "expected --workers 2 or more (they are compared with 1) and --trials 1 or more"
        )
    settings = SearchSettings(folds=3, epochs=5, preprocessing={"segments": 50}, max_params=100_000)
    grid = (("mlp", "original", "ft"), ("cnn", "original", "ft"))
    print(f"{available_cores()} cores; load average (1, 5, 15 min) before: {_load()}")
    walls, searching = {}, {}
    runs = (
        ("1", 1, None, False),
        (str(args.workers), args.workers, None, True),
        ("1x1", 1, 1, True),
    )
    for key, n, threads, processes in runs:
        with tempfile.TemporaryDirectory() as tmp:
            job = WorkerJob(
                "default", grid, args.trials, settings, f"journal:{Path(tmp) / 'j.log'}", tmp
            )
            start = time.perf_counter()
            stats = run_workers(job, n, None, processes=processes, threads=threads)
            walls[key] = time.perf_counter() - start
        searching[key] = max(s.wall_seconds for s in stats)  # without the processes' start
        where = "process(es)" if processes else "in this process"
        print(f"{n} worker(s) {where}, {stats[0].threads} thread(s) each: {walls[key]:.1f} s wall")
        for s in stats:
            print(
                f"  w{s.index}: {s.threads} threads, {s.trials} trials, {s.cpu_seconds:.1f} CPU s in "
                f"{s.wall_seconds:.1f} s = {s.cpu_seconds / max(s.wall_seconds, 1e-9):.2f} cores"
            )
    top = ceiling(args.workers)
    print(f"load average after: {_load()}")
    n = str(args.workers)
    print(f"speed-up {n} workers / 1 worker: {walls['1'] / walls[n]:.2f}x (goal >= 1.7x)")
    print(f"speed-up {n} workers / 1 one-thread worker: {walls['1x1'] / walls[n]:.2f}x")
    print(
        f"the workers' own wall time (loading the data and searching, without starting the "
        f"processes: {walls[n] - searching[n]:.1f} s of the {n}-worker run): "
        f"{searching['1'] / searching[n]:.2f}x over 1 worker"
    )
    print(
        f"ceiling: {n} one-thread torch processes at once do {top:.2f}x the work of one "
        f"alone on this machine; the study reached {walls['1'] / walls[n] / top:.0%} of it"
    )


if __name__ == "__main__":
    main()
