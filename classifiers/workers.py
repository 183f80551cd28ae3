"""Worker processes that search a study grid together on one storage, here and on other machines.

:func:`work` is one worker: it goes through the grid, fills each study's free slots
(:mod:`classifiers.slots`), and, on a storage with heartbeats, waits for the trials other
workers are running until every study holds its target, failing and retrying those of
dead workers (:class:`~classifiers.storage.Heartbeat`). :func:`run_workers` starts N of
them as processes on this machine, each on its own device and share of the CPU cores
(:mod:`classifiers.placement`), prints the progress of the whole grid as it goes
(:mod:`classifiers.progress`), and, once they are gone, fails and queues again the trials
a crashed worker left running. Several machines running
:func:`run_workers` on one PostgreSQL database work on the same studies. One-thread CPU
workers are forked, the others spawned (:func:`start_method`).

SQLite is refused for more than one worker (its writes lock the whole file and it has no
heartbeats); use ``journal:PATH`` on one machine or a PostgreSQL URL anywhere.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
import sys
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import optuna
import torch
from optuna.exceptions import ExperimentalWarning
from optuna.storages import BaseStorage, RetryHeartbeatStaleTrialCallback, fail_stale_trials
from optuna.storages._heartbeat import is_heartbeat_enabled
from optuna.trial import TrialState

from classifiers.placement import threads_per_worker, worker_device
from classifiers.progress import progress_line
from classifiers.search import (
    OWNER,
    SearchSettings,
    owner_gone,
    process_owner,
    search,
    study_name,
)
from classifiers.slots import counted, slot_state
from classifiers.storage import Heartbeat, open_storage
from collar_gym.data import Dataset

#: Where a worker process takes its episodes: a dataset, a folder, or ``default``
#: (:func:`collar_gym.sources.resolve_dataset` with no path).
Source = Dataset | str | Path | Literal["default"]

Say = Callable[[str], None]


def check_parallel_storage(storage: str | None, workers: int) -> None:
    """Refuse SQLite (the default storage included) for more than one worker process.

    :raises ValueError: saying what to use instead.
    """
    if workers > 1 and (storage is None or storage.startswith("sqlite")):
        raise ValueError(
            f"{workers} workers cannot share SQLite ({storage or 'the default OUT/optuna.db'}): "
            "its writers lock the whole file and it has no heartbeats to retry a dead worker's "
            "trial. Use --storage journal:OUT/optuna.journal on one machine, or "
            "--storage postgresql://USER@HOST/DB for one or many machines"
        )


@dataclass(frozen=True)
class WorkerJob:
    """What every worker of one study run is given (picklable: it travels to the processes).

    :param source: where the episodes come from (:data:`Source`); the search uses the
        training part of the fixed 80/20 split.
    :param grid: (model, treatment, inputs) of every study.
    :param trials: finished trials each study should hold.
    :param settings: the studies' settings.
    :param storage: the storage URL or ``journal:PATH`` (None: ``out/optuna.db``).
    :param out: the output folder (for the default storage).
    :param heartbeat: heartbeat settings of database servers (SQLite has none).
    :param device: ``auto``, ``cpu``, ``cuda`` or ``cuda:N``, as asked for the run.
    :param poll: seconds between looks at the storage while waiting for other workers.
    """

    source: Source
    grid: tuple[tuple[str, str, str], ...]
    trials: int
    settings: SearchSettings
    storage: str | None
    out: str
    heartbeat: Heartbeat = Heartbeat()
    device: str = "auto"
    poll: float = 5.0


@dataclass
class WorkerStats:
    """What one worker did.

    :param index: its index on this machine.
    :param device: the device it trained on.
    :param threads: its torch threads.
    :param trials: counted trials it ran (complete, or pruned by the median rule).
    :param cpu_seconds: its CPU time (all threads).
    :param wall_seconds: its wall time.
    """

    index: int
    device: str
    threads: int
    trials: int = 0
    cpu_seconds: float = 0.0
    wall_seconds: float = 0.0
    exitcode: int | None = field(default=0)


def _load_train(source: Source) -> Dataset:
    if isinstance(source, Dataset):
        dataset = source
    else:
        from collar_gym.sources import resolve_dataset

        dataset = resolve_dataset(None if source == "default" else source)
    return dataset.train_test_split()[0]


def _study(name: str, storage: BaseStorage) -> optuna.Study:
    return optuna.load_study(study_name=name, storage=storage)


def grid_studies(
    grid: Sequence[tuple[str, str, str]], objective: str, storage: BaseStorage
) -> Iterator[tuple[str, optuna.Study | None]]:
    """Each study of ``grid`` (``(model, treatment, inputs)`` entries) in ``storage``, in
    grid order: its name and the study, None where it has not been created yet."""
    for combo in grid:
        name = study_name(*combo, objective)
        try:
            study = _study(name, storage)
        except KeyError:  # not created yet
            study = None
        yield name, study


def _fail_stale(study: optuna.Study) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExperimentalWarning)
        fail_stale_trials(study)


def work(
    job: WorkerJob, index: int = 0, device: str | None = None, say: Say | None = print
) -> WorkerStats:
    """One worker: search every study of the grid until it holds its target (see the module).

    Without heartbeats (journal, SQLite) a worker stops once nothing is left to start: it
    cannot tell a slow worker from a dead one.

    :param job: the run's settings.
    :param index: the worker's index on this machine.
    :param device: the device it trains on (default: ``worker_device(job.device, index, ...)``).
    :param say: called with each progress line (None: silent).
    :return: what it did.
    """
    started, cpu = time.perf_counter(), time.process_time()
    device = device or worker_device(job.device, index, torch.cuda.device_count())
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    stats = WorkerStats(index, device, torch.get_num_threads())
    train = _load_train(job.source)
    store = open_storage(job.storage, job.out, job.heartbeat)
    names = {c: study_name(*c, job.settings.objective) for c in job.grid}
    left = list(job.grid)
    first, waited_on = True, None
    while left:
        for combo in list(left):
            if not first:
                study = _study(names[combo], store)
                _fail_stale(study)
                state = slot_state(study.get_trials(deepcopy=False), job.trials)
                if not state.startable:
                    if state.complete:
                        left.remove(combo)
                    continue
            study = search(train, *combo, job.trials, store, job.settings, say, device=device)
            if slot_state(study.get_trials(deepcopy=False), job.trials).complete:
                left.remove(combo)
        first = False
        if not left or not is_heartbeat_enabled(store):
            break
        if say and waited_on != left:
            say(
                f"waiting for trials running on other workers in {len(left)} studies: "
                + ", ".join(names[c] for c in left)
            )
            waited_on = list(left)
        time.sleep(job.poll)
    me = process_owner()
    stats.trials = sum(
        counted(t) and t.system_attrs.get(OWNER) == me
        for _, study in grid_studies(job.grid, job.settings.objective, store)
        for t in study.get_trials(deepcopy=False)
    )
    stats.cpu_seconds = time.process_time() - cpu
    stats.wall_seconds = time.perf_counter() - started
    return stats


def start_method(devices: Sequence[str], threads: int) -> str:
    """How :func:`run_workers` starts its processes: ``fork`` for one-thread CPU workers on
    Linux, ``spawn`` (a fresh interpreter) otherwise (macOS's system libraries are not safe
    to fork, which is why Python spawns there by default).

    A forked worker starts with this process's imports at once, where a spawned one first
    imports torch, Optuna and scikit-learn again (seconds each: the bulk of a small study's
    start-up). Forking is safe only there: torch's OpenMP thread pool does not survive a
    fork, so a forked worker that runs several threads after this process has used torch's
    pool waits forever (seen with torch 2.13's CPU build), a one-thread worker never starts a
    pool; and CUDA cannot be used in a forked child of a process that has initialised it.

    :param devices: every worker's device.
    :param threads: torch threads of each worker.
    """
    one_thread_cpu = threads == 1 and all(d == "cpu" for d in devices)
    return "fork" if one_thread_cpu and sys.platform.startswith("linux") else "spawn"


class WorkersFailed(RuntimeError):
    """Worker processes ended abnormally and left the grid incomplete."""


def _child(job: WorkerJob, index: int, device: str, threads: int, results: Any) -> None:
    torch.set_num_threads(threads)
    try:
        stats = work(job, index, device, lambda text: print(f"[w{index}] {text}", flush=True))
    except ValueError as err:  # a bad setting: the parent says it once, in one line
        results.put({"index": index, "error": str(err)})
        return
    except KeyboardInterrupt:  # Ctrl-C reaches every worker: the parent says what was kept
        sys.exit(130)
    results.put(asdict(stats))


def progress_counts(job: WorkerJob, storage: BaseStorage) -> tuple[int, int]:
    """(counted finished trials over the grid, trials the grid should hold)."""
    done = sum(
        min(job.trials, slot_state(study.get_trials(deepcopy=False), job.trials).finished)
        for _, study in grid_studies(job.grid, job.settings.objective, storage)
        if study is not None
    )
    return done, job.trials * len(job.grid)


def fail_dead_trials(job: WorkerJob, storage: BaseStorage, dead: Sequence[dict[str, Any]]) -> int:
    """Fail the running trials of dead workers and queue them again.

    The heartbeat does this on database servers after its grace period; for the workers of this
    machine the parent knows at once, and the journal storage has no heartbeat at all.

    :param job: the run's settings (its grid and retries).
    :param storage: the run's storage.
    :param dead: each dead worker's :func:`~classifiers.search.process_owner`, taken while it
        ran: the whole record, since ``host:pid`` alone names a process of another container
        of this host name as well.
    :return: the number of trials failed.
    """
    return len(_fail_running(job, storage, lambda t: t.system_attrs.get(OWNER) in dead))


def fail_orphaned_trials(job: WorkerJob, storage: BaseStorage) -> list[str]:
    """Fail, and queue again, the running trials whose process (recorded on the trial by
    :func:`~classifiers.search.search`) ran on this host and is gone: a run killed before
    it could fail them itself (``kill -9``, a power cut). Without this a journal or SQLite
    storage, which have no heartbeat, would hold them running for ever.

    :return: ``study#trial (host:pid)`` of each trial failed.
    """
    return [
        f"{name}#{t.number} ({t.system_attrs[OWNER]['host']}:{t.system_attrs[OWNER]['pid']})"
        for name, t in _fail_running(job, storage, lambda t: owner_gone(t.system_attrs.get(OWNER)))
    ]


def _fail_running(
    job: WorkerJob, storage: BaseStorage, dead: Callable[[optuna.trial.FrozenTrial], bool]
) -> list[tuple[str, optuna.trial.FrozenTrial]]:
    """Fail the grid's running trials that ``dead`` picks and queue each again (same
    configuration and slot, at most ``job.heartbeat.max_retry`` times).

    :return: (study name, trial) of each trial failed here.
    """
    failed = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExperimentalWarning)
        retry = RetryHeartbeatStaleTrialCallback(max_retry=job.heartbeat.max_retry)
        for name, study in grid_studies(job.grid, job.settings.objective, storage):
            if study is None:
                continue
            for t in study.get_trials(states=(TrialState.RUNNING,)):
                if dead(t):
                    try:
                        if storage.set_trial_state_values(t._trial_id, TrialState.FAIL):
                            retry(study, storage.get_trial(t._trial_id))
                            failed.append((name, t))
                    except optuna.exceptions.UpdateFinishedTrialError:
                        pass  # the heartbeat failed it first
    return failed


def run_workers(
    job: WorkerJob,
    workers: int,
    say: Say | None = print,
    processes: bool | None = None,
    monitor: float = 30.0,
    threads: int | None = None,
) -> list[WorkerStats]:
    """Search the grid with ``workers`` workers on this machine (see the module).

    :param job: the run's settings.
    :param workers: worker processes.
    :param say: called with progress lines (the parent's; workers print their own).
    :param processes: run the workers as processes (default: only when ``workers > 1``;
        one worker then runs in this process).
    :param monitor: seconds between progress lines of the whole grid.
    :param threads: torch threads of each worker process (default: :func:`threads_per_worker`).
    :return: each worker's :class:`WorkerStats`.
    :raises ValueError: for SQLite with several workers, a device that is not there, or a
        setting a worker refused (the first such message).
    :raises WorkersFailed: when workers failed and left the grid incomplete.
    :raises KeyboardInterrupt: on Ctrl-C, once the workers are stopped and their running
        trials failed (a rerun runs them again).
    """
    check_parallel_storage(job.storage, workers)
    n_cuda = torch.cuda.device_count()
    devices = [worker_device(job.device, i, n_cuda) for i in range(workers)]
    store = open_storage(job.storage, job.out, job.heartbeat)
    orphans = fail_orphaned_trials(job, store)
    if say and orphans:
        say(
            f"failed {len(orphans)} trial(s) left running by processes of this host that are "
            f"gone (a killed run): {', '.join(orphans)}; queued again, same configuration"
        )
    started = time.perf_counter()
    at_start, total = progress_counts(job, store)
    if say:
        say(
            progress_line(at_start, total, at_start, 0.0)
            + f"; {workers} worker(s) on {', '.join(sorted(set(devices)))}"
        )
    if not (workers > 1 if processes is None else processes):

        def with_progress(text: str) -> None:  # the grid's progress after each trial
            if say:
                say(text)
                if "] trial " in text:
                    say(
                        progress_line(
                            *progress_counts(job, store), at_start, time.perf_counter() - started
                        )
                    )

        return [work(job, 0, devices[0], with_progress if say else None)]

    threads = threads or threads_per_worker(workers)
    ctx = mp.get_context(start_method(devices, threads))
    results = ctx.Queue()
    procs = [
        ctx.Process(
            target=_child, args=(job, i, devices[i], threads, results), name=f"collar-worker-{i}"
        )
        for i in range(workers)
    ]
    env = {"OMP_NUM_THREADS": str(threads), "MKL_NUM_THREADS": str(threads)}
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)  # read by the children's OpenMP at start-up
    try:
        with warnings.catch_warnings():
            # Python >= 3.12 warns of any other thread at a fork; here those are pools that
            # OpenBLAS restarts in a child and torch's, which one-thread workers never enter
            warnings.filterwarnings(
                "ignore", "This process .* is multi-threaded", DeprecationWarning
            )
            for p in procs:
                p.start()
        # while they run: a dead one's pid no longer tells its start, its namespace
        owners = [process_owner(p.pid) for p in procs]
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    collected: dict[int, dict[str, Any]] = {}
    last, shown = time.perf_counter(), -1
    try:
        # until every worker has reported, or the silent ones are gone
        while len(collected) < len(procs) and (
            any(p.is_alive() for p in procs) or not results.empty()
        ):
            try:
                row = results.get(timeout=1.0)
                collected[row["index"]] = row
            except queue.Empty:
                pass
            if say and time.perf_counter() - last >= monitor:
                last = time.perf_counter()
                done, _ = progress_counts(job, store)
                if done != shown:
                    shown = done
                    say(progress_line(done, total, at_start, last - started))
    except KeyboardInterrupt:
        for p in procs:  # a worker started elsewhere than a terminal may not have had it
            p.terminate()
        for p in procs:
            p.join()
        fail_dead_trials(job, store, owners)
        raise
    for p in procs:
        p.join()
    errors = [row["error"] for row in collected.values() if "error" in row]
    if errors:
        raise ValueError(errors[0])
    stats = []
    for i, p in enumerate(procs):
        row = collected.get(i) or asdict(WorkerStats(i, devices[i], threads))
        row["exitcode"] = p.exitcode
        stats.append(WorkerStats(**row))
    dead = [owner for owner, p in zip(owners, procs, strict=True) if p.exitcode != 0]
    if dead:
        failed = fail_dead_trials(job, store, dead)
        codes = ", ".join(f"w{i}: {p.exitcode}" for i, p in enumerate(procs) if p.exitcode != 0)
        if say:
            say(
                f"workers ended abnormally ({codes}); {failed} of their running trials failed and queued again"
            )
        if progress_counts(job, store)[0] < total:
            raise WorkersFailed(
                f"workers ended abnormally ({codes}) and the studies are incomplete; rerun the "
                "same command to resume (finished trials are kept, their trials run again)"
            )
    if say:
        say(progress_line(*progress_counts(job, store), at_start, time.perf_counter() - started))
    return stats
