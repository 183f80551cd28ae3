"""Speed-up of the study's search with 2 worker processes over 1, and the CPU use of each.

A fixed small study (MLP and CNN, original, F/T, 8 trials of 3 folds, 5 epochs, PAA to 50
segments, 100 k parameter budget) on the default simulated data, searched on fresh journal
files, as ``collar-screw study`` runs them: by 1 worker in this process with all the cores'
torch threads (``--workers 1``), by 2 worker processes with half each (forked: one thread
each, :func:`classifiers.workers.start_method`), and by 1 forked one-thread worker process
(the per-process reference: what 2 one-thread workers should double). Each loads the data
itself; the figures are ratios of the wall times (goal: 2 workers at least 1.7x as fast as
1 in the process, printed as met or missed). An untimed 1-trial search runs first, so
the in-process reference does not pay the lazy imports that the forked runs inherit. The
load average before and after says what else ran.

The machine's own ceiling is measured in the same run: a fixed one-thread torch workload
(matrix products of the size a fold's layers multiply) timed alone and in N processes at
once, in ``--pairs`` interleaved pairs (the median pair is kept: a burst of other load
moves one pair). N one-thread processes can speed the study up over one by at most
N x (alone / together); on a virtual machine whose cores share a physical one, that is well
under N. A ceiling below 1, or one-thread workers above 100 % of it, says the machine was too
busy for the measurement to hold; the goal's speed-up above it is said to come from the
in-process worker's threads costing more than they gave.

    python benchmarks/bench_workers.py [--workers 2] [--trials 8] [--pairs 5]
"""

from __future__ import annotations

import multiprocessing
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from arguments import at_least, goal, parser_for  # beside this script

from classifiers.placement import available_cores
from classifiers.search import SearchSettings
from classifiers.workers import WorkerJob, WorkerStats, run_workers
from collar_gym.sources import describe_source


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


def ceiling(n: int, pairs: int) -> list[float]:
    """Per pair of timings, n x alone / together: the most n one-thread processes can speed
    up a one-thread torch job here. The pairs take turns, so drift reaches both sides alike."""
    with multiprocessing.get_context("spawn").Pool(n) as pool:
        pool.map(_matmuls, range(n))  # start and warm every process first
        ratios = []
        for _ in range(pairs):
            alone = pool.apply(_matmuls, (0,))
            together = max(pool.map(_matmuls, range(n)))
            ratios.append(n * alone / together)
    return ratios


def search(
    workers: int, trials: int, threads: int | None, processes: bool
) -> tuple[float, list[WorkerStats]]:
    """Wall seconds and the workers' stats of the study's search on a fresh journal file."""
    settings = SearchSettings(folds=3, epochs=5, preprocessing={"segments": 50}, max_params=100_000)
    grid = (("mlp", "original", "ft"), ("cnn", "original", "ft"))
    with tempfile.TemporaryDirectory() as tmp:
        job = WorkerJob("default", grid, trials, settings, f"journal:{Path(tmp) / 'j.log'}", tmp)
        start = time.perf_counter()
        stats = run_workers(job, workers, None, processes=processes, threads=threads)
        return time.perf_counter() - start, stats


def main() -> None:
    parser = parser_for(__doc__)
    parser.add_argument("--workers", type=at_least(2), default=2,
                        help="worker processes compared with 1 worker")  # fmt: skip
    parser.add_argument("--trials", type=at_least(1), default=8,
                        help="trials per (model, treatment, inputs) of the grid")  # fmt: skip
    parser.add_argument("--pairs", type=at_least(1), default=5,
                        help="interleaved alone/together timings of the ceiling")  # fmt: skip
    args = parser.parse_args()
    print(f"{available_cores()} cores; load average (1, 5, 15 min) before: {_load()}")
    print(f"data: {describe_source()}")
    # the first search in a process imports what the forked runs then inherit for free
    warm, _ = search(1, 1, None, False)
    print(f"warm-up: 1 trial in this process, {warm:.1f} s (untimed)")
    walls, searching = {}, {}
    runs = (
        ("1", 1, None, False),
        (str(args.workers), args.workers, None, True),
        ("1x1", 1, 1, True),
    )
    for key, n, threads, processes in runs:
        walls[key], stats = search(n, args.trials, threads, processes)
        searching[key] = max(s.wall_seconds for s in stats)  # without the processes' start
        where = "process(es)" if processes else "in this process"
        print(f"{n} worker(s) {where}, {stats[0].threads} thread(s) each: {walls[key]:.1f} s wall")
        for s in stats:
            print(
                f"  w{s.index}: {s.threads} threads, {s.trials} trials, {s.cpu_seconds:.1f} CPU s in "
                f"{s.wall_seconds:.1f} s = {s.cpu_seconds / max(s.wall_seconds, 1e-9):.2f} cores"
            )
    pairs = ceiling(args.workers, args.pairs)
    print(f"load average after: {_load()}")
    n = str(args.workers)
    print(f"speed-up {n} workers / 1 worker: {walls['1'] / walls[n]:.2f}x")
    print(goal(f"speed-up of {n} workers over 1", walls["1"] / walls[n], ">=", 1.7, "x"))
    print(f"speed-up {n} workers / 1 one-thread worker: {walls['1x1'] / walls[n]:.2f}x")
    print(
        f"the workers' own wall time (loading the data and searching, without starting the "
        f"processes: {walls[n] - searching[n]:.1f} s of the {n}-worker run): "
        f"{searching['1'] / searching[n]:.2f}x over 1 worker"
    )
    top = float(np.median(pairs))
    reached = walls["1x1"] / walls[n] / top
    print(
        f"ceiling: {n} one-thread torch processes at once do {top:.2f}x the work of one "
        f"alone on this machine (median of {len(pairs)} pairs; {min(pairs):.2f} to "
        f"{max(pairs):.2f}); the {n} one-thread workers over 1 reached {reached:.0%} of it"
    )
    if top < 1:
        print(f"  not a valid measurement: a ceiling below 1 means {n} processes did less work "
              "together than one alone; the machine is too busy")  # fmt: skip
    elif reached > 1:
        print("  not a valid measurement: above 100 % of the ceiling, the ceiling's timings "
              "and the study's met different loads")  # fmt: skip
    if walls["1"] / walls[n] > top:
        print(f"  the speed-up over 1 worker in this process is above the ceiling: with all "
              f"the cores' threads it took {walls['1']:.1f} s, one thread in a process "
              f"{walls['1x1']:.1f} s; the difference is its threads' cost, no gain of the workers")  # fmt: skip


if __name__ == "__main__":
    main()
