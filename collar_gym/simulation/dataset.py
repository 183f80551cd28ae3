"""Simulated datasets: many episodes over the available cores, and the cached default one."""

from __future__ import annotations

import ctypes
import fcntl
import math
import multiprocessing
import os
import re
import shutil
import signal
import sys
import tempfile
import threading
import time
import warnings
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures import process as _process_module
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from collar_gym.data import DataError, Dataset, Episode, load_dataset, write_dataset
from collar_gym.paths import CACHE_ENV, cache_dir
from collar_gym.simulation.params import Conditions, SimParams
from collar_gym.simulation.simulator import SIM_VERSION, Simulator

#: The default dataset: as many episodes as the public one, from seed 0.
DEFAULT_EPISODES = 479
DEFAULT_SEED = 0
#: In a log (output not a terminal) the progress is a line per this share of the episodes.
LOG_SHARE = 0.1

_worker_sim: Simulator | None = None


def episode_id(seed: int, index: int) -> str:
    """The id of episode ``index`` of the dataset simulated from ``seed``."""
    return f"sim{seed}-{index:04d}"


def episode_conditions(n: int, seed: int, params: SimParams | None = None) -> list[Conditions]:
    """The conditions of the ``n`` episodes of ``seed``: one child seed per episode, so
    episode ``i`` is the same whatever ``n`` and whatever the number of workers."""
    children = np.random.SeedSequence(seed).spawn(n)
    return [Conditions.sample(np.random.default_rng(c), params) for c in children]


#: prctl(2) option: the signal a process gets when its parent dies (Linux).
_PR_SET_PDEATHSIG = 1
#: Seconds between two looks at the parent where prctl is not available.
_PARENT_POLL_S = 0.5


def _exit_with_parent(parent: int) -> None:
    """End this worker when the process that started it dies, even by SIGKILL.

    A pool's own clean-up runs only when the parent lives to run it; killed, it leaves
    workers blocked forever on a pipe nobody reads. On Linux the kernel sends SIGKILL on
    the parent's death (``PR_SET_PDEATHSIG``); elsewhere a daemon thread polls the parent pid.
    """
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0:
            if os.getppid() != parent:  # it died before the request took effect
                os._exit(1)
            return

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(_PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _terminate(pool: ProcessPoolExecutor) -> None:
    """Drop a pool's queued work and end its workers at once (a plain shutdown waits for them)."""
    # the executor has no public way to stop running work before Python 3.14's terminate_workers
    processes = list(getattr(pool, "_processes", None) or {})
    pool.shutdown(wait=False, cancel_futures=True)
    # the queue's feeder thread may be blocked writing chunks no worker will read: without
    # this, the interpreter's exit joins it forever
    call_queue = getattr(pool, "_call_queue", None)
    if call_queue is not None:
        call_queue.cancel_join_thread()
    for pid in processes:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    # the pool's manager thread closes its wake-up pipe as it ends; the interpreter's exit
    # would write to that pipe once more ("Bad file descriptor" printed at exit): wait for
    # the thread, then take its pipe off the list the exit handler wakes
    manager = getattr(pool, "_executor_manager_thread", None)
    if manager is not None:
        manager.join(timeout=10)
        if not manager.is_alive():
            _process_module._threads_wakeups.pop(manager, None)


def _init_worker(params: SimParams, parent: int | None = None) -> None:
    global _worker_sim
    if parent is not None:
        _exit_with_parent(parent)
    _worker_sim = Simulator(params)


class _EpisodeProgress:
    """A bar on a terminal; in a log, where a bar shows only once it is full, a line per
    :data:`LOG_SHARE` of the episodes with the time taken and the time left."""

    def __init__(self, n: int, enabled: bool) -> None:
        console = Console()
        self.n, self.done, self.start = n, 0, time.monotonic()
        self.lines = enabled and not console.is_terminal
        self.every = max(1, math.ceil(n * LOG_SHARE))
        self.bar = Progress(
            TextColumn("simulating"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
            console=console, disable=not enabled or self.lines,
        )  # fmt: skip
        self.task = self.bar.add_task("episodes", total=n)

    def __enter__(self) -> _EpisodeProgress:
        self.bar.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.bar.stop()

    def advance(self) -> None:
        self.done += 1
        self.bar.advance(self.task)
        if self.lines and (self.done % self.every == 0 or self.done == self.n):
            taken = time.monotonic() - self.start
            left = taken / self.done * (self.n - self.done)
            print(f"simulating: {self.done}/{self.n} episodes, {taken:.0f} s, "
                  f"about {left:.0f} s left", flush=True)  # fmt: skip


def _simulate_one(job: tuple[Conditions, str]) -> Episode:
    assert _worker_sim is not None
    return _worker_sim.run(*job)


def _check_set(n: int, seed: int) -> None:
    """Refuse a count or a seed that names no simulated set (before any cache file is made)."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n={n!r}: expected an integer number of episodes, 1 or more")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed={seed!r}: expected an integer seed, 0 or more")


def simulate_dataset(
    n: int,
    seed: int = 0,
    workers: int | None = None,
    progress: bool = True,
    params: SimParams | None = None,
    start: int = 0,
) -> Dataset:
    """Simulate ``n`` episodes from ``seed``, spread over processes.

    :param n: number of episodes.
    :param seed: the dataset's seed; the result is identical for a seed whatever ``workers``.
    :param workers: processes to use (default: the available cores; 1 runs in this process).
        They end with this process: at once on an exception or Ctrl-C, and on their own
        when it is killed (no orphans); a worker that dies is an error, never a hang.
    :param progress: show the progress: a bar on a terminal, else a line per tenth.
    :param params: simulator parameters (default :class:`SimParams`).
    :param start: simulate only the episodes from this index on (the rest of a set whose
        first ``start`` episodes are at hand: episode ``i`` is the same whatever ``n``).
    :return: the episodes in index order.
    :raises ValueError: for parameters the simulator cannot run (:class:`Simulator`).
    :raises ChildProcessError: when a worker process died (killed, out of memory).
    """
    _check_set(n, seed)
    if isinstance(start, bool) or not isinstance(start, (int, np.integer)):
        raise ValueError(f"start={start!r}: expected an integer episode index")
    if not 0 <= start < n:
        raise ValueError(f"n={n}, start={start}: expected 0 <= start < n")
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1
    ):
        raise ValueError(f"workers={workers!r}: expected an integer, 1 or more (None: the cores)")
    params = params or SimParams()
    # what it refuses is said here, not as workers dying in their start-up; in-process it runs
    simulator = Simulator(params)
    conditions = episode_conditions(n, seed, params)
    jobs = [(conditions[i], episode_id(seed, i)) for i in range(start, n)]
    workers = min(len(jobs), workers or len(os.sched_getaffinity(0)))
    episodes: list[Episode] = []
    with _EpisodeProgress(len(jobs), progress) as bar:
        if workers <= 1:
            for job in jobs:
                episodes.append(simulator.run(*job))
                bar.advance()
        else:
            # fork: workers need no re-import of the caller's script (no __main__ guard needed)
            method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
            context = multiprocessing.get_context(method)
            pool = ProcessPoolExecutor(workers, context, _init_worker, (params, os.getpid()))
            try:
                chunk = max(1, len(jobs) // (8 * workers))
                for episode in pool.map(_simulate_one, jobs, chunksize=chunk):
                    episodes.append(episode)
                    bar.advance()
            except BrokenProcessPool:
                _terminate(pool)
                raise ChildProcessError(
                    "a simulation worker process died (killed, or out of memory) before its "
                    "episodes were done; nothing was kept: run it again"
                ) from None
            except BaseException:  # Ctrl-C included: stop the workers now, not after their queue
                _terminate(pool)
                raise
            pool.shutdown()
    return Dataset(episodes)


def default_key(
    params: SimParams | None = None, n: int = DEFAULT_EPISODES, seed: int = DEFAULT_SEED
) -> str:
    """The cache key of a simulated dataset: simulator version, MuJoCo's version (another
    physics engine build may give other episodes), parameters, size and seed."""
    import mujoco

    params = params or SimParams()
    return f"sim-v{SIM_VERSION}-mj{mujoco.__version__}-{params.digest()}-n{n}-s{seed}"


def cached_dataset(
    n: int = DEFAULT_EPISODES,
    seed: int = DEFAULT_SEED,
    params: SimParams | None = None,
    workers: int | None = None,
    progress: bool = True,
) -> Dataset:
    """A simulated dataset from the cache, generated and written there on first use.

    The folder ``cache_dir()/simulated/<key>`` holds it in the public layout. One process
    generates it under a file lock while concurrent first uses wait; it is written to a
    temporary folder and renamed into place, so no reader ever sees half of it (the
    temporary folder a killed generation leaves is removed by the next one of the set). A
    cached set that no longer loads (a file of it truncated or damaged) is said in a warning
    and simulated again. A cached set of the same simulator, parameters and seed with fewer
    episodes is its beginning (episode ``i`` is the same whatever ``n``): the largest that
    loads is loaded and only the rest simulated (said when ``progress``).
    """
    _check_set(n, seed)
    params = params or SimParams()
    root = cache_dir() / "simulated"
    folder = root / default_key(params, n, seed)
    found = _load_cached(folder)
    if isinstance(found, Dataset):  # a read-only cache serves the sets it holds
        return found
    try:
        root.mkdir(parents=True, exist_ok=True)
        lock = open(folder.parent / (folder.name + ".lock"), "w")  # the key has dots
    except OSError as error:  # said before minutes of simulation, not after
        raise type(error)(
            error.errno,
            f"{root}: cannot write the simulated sets' cache there to simulate {folder.name} "
            f"({error.strerror or error}); expected a writable folder (set ${CACHE_ENV} to "
            "another)",
        ) from None
    # one process generates, the others wait for it (the lock is released at exit too)
    with lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        found = _load_cached(folder)
        if isinstance(found, Dataset):  # another process generated it meanwhile
            return found
        if found is not None:
            warnings.warn(
                f"the cached simulated set {folder} does not load ({found}): simulating it again",
                stacklevel=2,
            )
            shutil.rmtree(folder)
        for stale in root.glob(f".{folder.name}.tmp-*"):  # a killed generation's, under the lock
            shutil.rmtree(stale, ignore_errors=True)
        head = _cached_beginning(root, params, n, seed)
        if head is not None and progress:
            print(f"simulating: the first {len(head)} of {n} episodes are cached "
                  f"({Path(head.root).name}); simulating the rest", flush=True)  # fmt: skip
        done = [] if head is None else list(head)
        dataset = Dataset(done + list(simulate_dataset(
            n, seed, workers=workers, progress=progress, params=params, start=len(done)
        )))  # fmt: skip
        tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.tmp-", dir=root))
        try:
            write_dataset(dataset, tmp / "data", overwrite=True)
            os.replace(tmp / "data", folder)
        except OSError:  # the folder appeared meanwhile (copied in by hand): keep it
            if not (folder / "meta.csv").exists():
                raise
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    return load_dataset(folder)


def _load_cached(folder: Path) -> Dataset | DataError | None:
    """The cached set in ``folder``: None when there is none, the error when it does not load."""
    if not (folder / "meta.csv").exists():
        return None
    try:
        return load_dataset(folder)
    except DataError as error:
        return error


def _cached_beginning(root: Path, params: SimParams, n: int, seed: int) -> Dataset | None:
    """The largest cached set of ``params`` and ``seed`` with fewer than ``n`` episodes that
    loads (see :func:`cached_dataset`; one that does not is said and passed over); None
    when there is none."""
    sizes = []
    for path in root.iterdir():
        found = re.search(r"-n(\d+)-", path.name)
        m = int(found.group(1)) if found else 0
        if 0 < m < n and path.name == default_key(params, m, seed) and (path / "meta.csv").exists():
            sizes.append((m, path))
    for _, path in sorted(sizes, reverse=True):
        loaded = _load_cached(path)
        if isinstance(loaded, Dataset):
            return loaded
        warnings.warn(
            f"the cached simulated set {path} does not load ({loaded}): not reusing it",
            stacklevel=3,
        )
    return None


def default_dataset(progress: bool = True) -> Dataset:
    """The project's default data: 479 simulated episodes from seed 0 (generated once, cached)."""
    return cached_dataset(DEFAULT_EPISODES, DEFAULT_SEED, progress=progress)


def class_frequencies(labels: Sequence[int] | np.ndarray) -> dict[str, float]:
    """Fraction of each class (mounted, not mounted, jammed) among labels."""
    from collar_gym.data import CLASSES

    counts = np.bincount(np.asarray(labels, dtype=int), minlength=len(CLASSES))
    return {c: float(k) / max(1, len(labels)) for c, k in zip(CLASSES, counts, strict=True)}
