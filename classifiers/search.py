"""Hyperparameter search with Optuna: one persistent study per (model, treatment, inputs).

Objectives
----------
``mounted_precision`` (the paper's, maximised): the mean over the folds of the precision of
the "mounted" verdict. ``task_cost`` (minimised): the mean over the folds of the expected
verdict cost under :data:`collar_gym.costs.DEFAULT_COSTS`.

The paper's objective alone can favour models that rarely say "mounted": precision counts
only the episodes a model calls mounted, so a model that says "mounted" only when it is very
sure, and calls most good assemblies failures, has a high mounted precision while its
mounted recall collapses and the line scraps good collars. Nothing in the objective
rewards catching jams either (the paper's Original rows reach 0.95 precision with 0.00
jammed recall). The task cost prices every kind of error at once (a jam passed as mounted
10, a failed mount passed 5, a false alarm 2), so neither degenerate answer pays off.

Storage: :mod:`classifiers.storage`.

Resuming
--------
``n_trials`` is the number of finished (complete or pruned) trials a study should hold,
exactly, however many workers search it (:mod:`classifiers.slots`): a search on a study
that already holds some runs only the missing ones, so rerunning an
interrupted command resumes it without losing finished trials, and rerunning a finished
one trains nothing. With a parameter budget (``max_params``), configurations over it are
drawn, recorded as pruned with ``over_budget`` and not counted. A study records the
settings it was created with (data, folds, epochs, pre-processing, seed, budget) and
refuses to continue under others.
"""

from __future__ import annotations

import contextlib
import gc
import hashlib
import logging
import os
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import optuna
from optuna.exceptions import DuplicatedStudyError
from optuna.storages import BaseStorage
from optuna.study import StudyDirection
from optuna.trial import TrialState

from classifiers.cv import RunSpec, cross_validate
from classifiers.estimator import TimeSeriesClassifier
from classifiers.metrics import undefined_metrics
from classifiers.models import build_model, default_params, search_space
from classifiers.slots import (
    SLOT,
    UNCOUNTED,
    Surplus,
    attempt,
    claim_slot,
    counted,
    slot_sampler,
    slot_state,
    uncounted,
)
from collar_gym.data import Dataset, resolve_channels
from collar_gym.preprocessing import Pipeline

Objective = Literal["mounted_precision", "task_cost"]

#: Objective name -> (the fold metric it averages, the optimisation direction).
OBJECTIVES: dict[str, tuple[str, str]] = {
    "mounted_precision": ("mounted_precision", "maximize"),
    "task_cost": ("expected_cost", "minimize"),
}

#: Trial states that count as finished work: kept on resume, counted towards ``n_trials``.
FINISHED = (TrialState.COMPLETE, TrialState.PRUNED)


def study_name(model: str, treatment: str, inputs: str, objective: str) -> str:
    """The deterministic name of the study of one (model, treatment, inputs, objective)."""
    return f"{model}-{treatment}-{inputs}-{objective}"


def data_fingerprint(dataset: Dataset) -> str:
    """A short hash of the episodes' ids, labels and lengths: which data a study saw."""
    h = hashlib.sha256()
    for e in dataset:
        h.update(f"{e.id}:{e.label}:{len(e)};".encode())
    return h.hexdigest()[:16]


@dataclass(frozen=True)
class SearchSettings:
    """The settings a study is created with and must keep.

    :param folds: cross-validation folds per trial.
    :param epochs: the most training epochs (None: the estimator's default).
    :param preprocessing: :class:`~collar_gym.preprocessing.Pipeline` keyword arguments
        (e.g. ``{"segments": 50}``); JSON-ready, since the study records them.
    :param seed: seed of the sampler, the treatments and the estimators.
    :param objective: ``mounted_precision`` or ``task_cost``.
    :param max_params: a parameter budget: a sampled configuration with more trainable
        parameters is set aside untrained (a pruned trial marked ``over_budget``, not
        counted towards ``n_trials``) and another one is drawn. None: no budget (the paper's).
    """

    folds: int = 10
    epochs: int | None = None
    preprocessing: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    objective: Objective = "mounted_precision"
    max_params: int | None = None

    def __post_init__(self) -> None:
        if self.objective not in OBJECTIVES:
            raise ValueError(
                f"unknown objective {self.objective!r}: expected one of {list(OBJECTIVES)}"
            )


#: Seconds a worker waits for the settings of a study that another one has just created.
SETTINGS_WAIT = 10.0


def open_study(storage: BaseStorage, name: str, direction: str) -> tuple[optuna.Study, bool]:
    """The study ``name`` (created if new) and whether this call created it.

    The storage creates a name once (a unique key in a database, the order of a journal), so
    of several workers that start a new study at the same moment exactly one is its creator,
    the one that records its settings (:func:`_check_settings`).

    :param storage: from :func:`classifiers.storage.open_storage`.
    :param name: the study's name (:func:`study_name`).
    :param direction: ``maximize`` or ``minimize``.
    """
    try:
        storage.create_new_study([StudyDirection[direction.upper()]], name)
        created = True
    except DuplicatedStudyError:
        created = False
    pruner = optuna.pruners.MedianPruner(n_startup_trials=5, n_warmup_steps=1)
    return optuna.load_study(study_name=name, storage=storage, pruner=pruner), created


def _check_settings(
    study: optuna.Study,
    recorded: dict[str, Any],
    storage: BaseStorage,
    created: bool,
    wait: float | None = None,
) -> None:
    """Record the settings of a study this worker created; check those of one it joins.

    Only the creator writes: two workers that both found no settings and both wrote theirs,
    one key at a time, left a mix of the two and neither was refused.

    :param wait: seconds to wait for the creator's record (None: :data:`SETTINGS_WAIT`).
    :raises ValueError: naming each setting that differs, or saying that the study holds
        none ``wait`` seconds on (its creator stopped before writing them).
    """
    wait = SETTINGS_WAIT if wait is None else wait
    if created:
        _check_heartbeat(study, storage)  # first: a worker that sees every setting sees it
        for key, value in recorded.items():
            study.set_user_attr(key, value)
        return
    # the creator writes its settings one key at a time: wait for them
    attrs = study.user_attrs
    deadline = time.monotonic() + wait
    while not recorded.keys() <= attrs.keys() and time.monotonic() < deadline:
        time.sleep(0.05)
        attrs = study.user_attrs
    if not recorded.keys() & attrs.keys():
        raise ValueError(
            f"study {study.study_name!r} in this storage records no settings {wait:g} s after "
            "it was created: the process that created it stopped before writing them; delete "
            f"it (optuna delete-study --study-name {study.study_name} --storage URL) or use "
            "another --storage/--out"
        )
    refuse_other_settings(study, recorded)
    _check_heartbeat(study, storage)


#: User attribute of a study: the heartbeat interval its workers beat at (database servers).
HEARTBEAT = "heartbeat"


def _check_heartbeat(study: optuna.Study, storage: BaseStorage) -> None:
    """Record the heartbeat a database server's workers beat at, and refuse another: a
    worker whose grace is shorter than another's interval fails that one's live trials as
    stale, and the work is done twice (a storage without heartbeats records nothing; a
    study created before heartbeats were recorded takes the first one asked)."""
    interval = getattr(storage, "get_heartbeat_interval", lambda: None)()
    if interval is None:
        return
    stored = study.user_attrs.get(HEARTBEAT)
    if stored is None:
        study.set_user_attr(HEARTBEAT, interval)
    elif stored != interval:
        raise ValueError(
            f"study {study.study_name!r} is searched with --heartbeat {stored} on this storage, "
            f"asked {interval}: a worker with a shorter grace would fail the others' live "
            f"trials as stale; use --heartbeat {stored}"
        )


def refuse_other_settings(study: optuna.Study, recorded: dict[str, Any]) -> None:
    """Refuse a study whose stored settings differ from ``recorded`` (one it lacks differs).

    :raises ValueError: naming each setting, stored and asked.
    """
    attrs = study.user_attrs
    differ = {k: (attrs.get(k), v) for k, v in recorded.items() if attrs.get(k) != v}
    if differ:
        detail = ", ".join(f"{k}: stored {a!r}, asked {b!r}" for k, (a, b) in differ.items())
        raise ValueError(
            f"study {study.study_name!r} in this storage was run with other settings ({detail}); "
            "use another --storage/--out or the same settings"
        )


def recorded_settings(
    model: str, treatment: str, inputs: str, settings: SearchSettings, train: Dataset
) -> dict[str, Any]:
    """What a study records of its run and every later run must match."""
    return {
        "model": model, "treatment": treatment, "inputs": inputs, "folds": settings.folds,
        "epochs": settings.epochs, "preprocessing": settings.preprocessing, "seed": settings.seed,
        "max_params": settings.max_params, "data": data_fingerprint(train),
    }  # fmt: skip


def n_finished(study: optuna.Study) -> int:
    """Complete and pruned trials of a study, those set aside (over budget, surplus) left out."""
    return sum(counted(t) for t in study.get_trials(deepcopy=False, states=FINISHED))


def worker_id(pid: int | None = None) -> str:
    """``host:pid`` of a process of this machine (default: this one), recorded on its trials."""
    return f"{socket.gethostname()}:{pid or os.getpid()}"


#: System attribute of a running trial: the process running it (:func:`process_owner`).
OWNER = "owner"


def _process_start(pid: int) -> str | None:
    """When process ``pid`` started (clock ticks since boot, from ``/proc``), so that a pid
    reused by another process is not taken for the one that ran a trial; None where
    ``/proc`` does not say (no such process, or no ``/proc``)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat.rsplit(")", 1)[1].split()[19]  # field 22; the name in (...) may hold spaces


def _read_id(path: str) -> str | None:
    """The first line of a system file naming this machine or boot; None where there is none."""
    try:
        return Path(path).read_text().strip() or None
    except OSError:
        return None


def _pid_namespace(pid: int) -> str | None:
    """The pid namespace of process ``pid`` (``pid:[inode]``): containers of one host each
    number their processes in their own; None where ``/proc`` does not say."""
    try:
        return os.readlink(f"/proc/{pid}/ns/pid")
    except OSError:
        return None


def process_owner(pid: int | None = None) -> dict[str, Any]:
    """Who runs a process (default: this one), recorded on the trials it runs: the host name
    and pid, when it started, and what tells this machine's processes from those of others
    with the same host name (cloned machines, containers): the installation's
    ``/etc/machine-id``, the kernel's boot id and the pid namespace (each None where the
    system does not say)."""
    pid = pid or os.getpid()
    return {
        "host": socket.gethostname(), "pid": pid, "start": _process_start(pid),
        "machine": _read_id("/etc/machine-id"), "boot": _read_id("/proc/sys/kernel/random/boot_id"),
        "pidns": _pid_namespace(pid),
    }  # fmt: skip


def owner_gone(owner: Any) -> bool:
    """Whether the process that ``owner`` (from :func:`process_owner`) names has ended.

    Only a process this one can see is told: of this host name and machine, and, in this
    boot, of this pid namespace. A process of this machine before a reboot has ended. False
    for another machine's (one with another machine id), another container's (another pid
    namespace), another boot's where the machine id is unknown, and no owner: the
    heartbeat of a database server finds those. Owners recorded before the machine, boot
    and namespace were (older runs) are judged by host name, pid and start alone."""
    if not isinstance(owner, dict) or owner.get("host") != socket.gethostname():
        return False
    me = process_owner()

    def differs(key: str) -> bool:
        return None not in (owner.get(key), me[key]) and owner[key] != me[key]

    if differs("machine"):
        return False
    if differs("boot"):  # this machine rebooted, if it is this machine
        return me["machine"] is not None and owner.get("machine") == me["machine"]
    if differs("pidns"):
        return False
    pid = int(owner["pid"])
    if owner.get("start") is not None and Path("/proc/self/stat").exists():
        return _process_start(pid) != owner["start"]
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:  # alive, another user's
        return False
    return False


class NothingFits(ValueError):
    """Every configuration drawn for a study was over the parameter budget."""


class FailedElsewhere(Exception):
    """A running trial of this worker that another worker has failed: its heartbeat looked
    stale (this process was paused, or out of reach of the database, for longer than the
    grace period) and the other queued it again (:class:`~classifiers.storage.Heartbeat`)."""


class _QuietStops(logging.Filter):
    """Drops Optuna's warnings about a trial failed by Ctrl-C or by another worker
    (:class:`FailedElsewhere`; its whole traceback, then its value): the command says in one
    line what an interrupt kept, the search what became of the trial."""

    def __init__(self) -> None:
        super().__init__()
        self.dropped: str | None = None

    def filter(self, record: logging.LogRecord) -> bool:
        text = record.getMessage()
        if record.exc_info and isinstance(record.exc_info[1], (KeyboardInterrupt, FailedElsewhere)):
            self.dropped = text.split(" failed", 1)[0] + " failed with value"
            return False
        if self.dropped and text.startswith(self.dropped):
            self.dropped = None
            return False
        return True


logging.getLogger("optuna.study._optimize").addFilter(_QuietStops())


@contextlib.contextmanager
def _noticed_interrupts() -> Iterator[Callable[[], None]]:
    """Ctrl-C that lands while a garbage collection runs a finaliser (SQLAlchemy's, torch's:
    one runs after every trial) is printed as "Exception ignored" and lost, and the search
    would go on. Here the SIGINT handler also records it, and the check this yields raises
    it again (call it at each trial); the lost one is not printed. Only in the main thread
    with Python's own handler in place (an ignored SIGINT stays ignored). An error raised
    after a Ctrl-C arrived, which it caused, comes out as the :class:`KeyboardInterrupt`.

    :return: the check, which raises :class:`KeyboardInterrupt` once one has arrived.
    """
    seen = threading.Event()

    def check() -> None:
        if seen.is_set():
            raise KeyboardInterrupt

    main = threading.current_thread() is threading.main_thread()
    if not main or signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield check
        return

    def on_sigint(signum: int, frame: Any) -> None:
        seen.set()
        signal.default_int_handler(signum, frame)

    def unraisable(hook: Any) -> None:
        if not isinstance(hook.exc_value, KeyboardInterrupt):
            previous(hook)

    previous = sys.unraisablehook
    signal.signal(signal.SIGINT, on_sigint)
    sys.unraisablehook = unraisable
    try:
        yield check
    except Exception as error:
        # what a Ctrl-C cut short fails after it (Optuna failing the trial on a connection
        # whose commit it interrupted: "database is locked"): the interrupt, said as one
        if seen.is_set():
            raise KeyboardInterrupt from error
        raise
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        sys.unraisablehook = previous


def model_input_shape(
    inputs: str, preprocessing: dict[str, Any], channels: Sequence[str]
) -> tuple[int, int] | None:
    """(time steps, channels) the pre-processing gives the model, or None while lengths vary."""
    pipeline = Pipeline(channels=inputs, **preprocessing)
    steps = pipeline.steps
    return None if steps is None else (steps, len(resolve_channels(inputs, channels)))


def over_budget(
    model: str, params: dict[str, Any], shape: tuple[int, int] | None, max_params: int | None
) -> int | None:
    """The trainable parameters of ``model`` with ``params`` where they exceed ``max_params``;
    None within the budget, without one (``max_params`` None) or while lengths vary."""
    if max_params is None or shape is None:
        return None
    size = build_model(model, params, shape[1], shape[0]).n_params
    return size if size > max_params else None


#: User attribute of a trial: the folds (0-based) where its objective's metric is undefined
#: and counted as 0 (:func:`classifiers.metrics.undefined_metrics`); absent where none.
UNDEFINED_FOLDS = "undefined_folds"


def _progress_line(study: optuna.Study, trial: optuna.trial.FrozenTrial, metric: str) -> str:
    undefined = trial.user_attrs.get(UNDEFINED_FOLDS)
    note = (
        f"  [{metric} undefined (0/0) in fold {', '.join(str(i + 1) for i in undefined)}, "
        "counted as 0]"
        if undefined
        else ""
    )
    folds = trial.user_attrs.get("fold_scores", [])
    value = f"{trial.value:.4f}" if trial.value is not None else "-"
    secs = trial.duration.total_seconds() if trial.duration else 0.0
    params = ", ".join(
        f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in trial.params.items()
    )
    return (
        f"[{study.study_name}] trial {trial.number} {trial.state.name.lower()} "
        f"mean={value} folds=[{', '.join(f'{s:.3f}' for s in folds)}] {secs:.1f}s  {params}" + note
    )


def search(
    train: Dataset,
    model: str,
    treatment: str,
    inputs: str,
    n_trials: int,
    storage: BaseStorage,
    settings: SearchSettings = SearchSettings(),
    progress: Callable[[str], None] | None = print,
    estimator_cls: type[TimeSeriesClassifier] = TimeSeriesClassifier,
    device: str = "auto",
) -> optuna.Study:
    """Run (or resume) the study of one (model, treatment, inputs) until it holds ``n_trials``.

    Each trial samples a configuration from the model's Table 1 space, cross-validates it
    on ``train`` and returns the fold mean of the objective's metric. After each fold the
    running mean is reported, and :class:`optuna.pruners.MedianPruner` stops trials whose
    running mean is worse than the median of earlier trials at the same fold (after 5
    finished trials, from the second fold on). Each trial keeps its per-fold metrics
    (``cv``), fold scores, model parameters and training times as user attributes, and the
    folds where the objective's metric was undefined and counted as 0 (:data:`UNDEFINED_FOLDS`).
    Of workers that start a new study at once, the one that created it records its
    settings (:func:`open_study`). A trial that another worker fails while this one runs it
    (:class:`FailedElsewhere`) is said in one line and the search goes on.

    :param train: the training part (folds are drawn from it).
    :param model: model name.
    :param treatment: imbalance treatment.
    :param inputs: channel group.
    :param n_trials: finished trials the study should hold (see the module's "Resuming").
    :param storage: from :func:`classifiers.storage.open_storage`.
    :param settings: folds, epochs, pre-processing, seed and objective.
    :param progress: called with one line per finished trial (None: silent).
    :param estimator_cls: the estimator class.
    :param device: where the estimators train (``auto``, ``cpu``, ``cuda``, ``cuda:1``...).
    :return: the study (it may still lack trials that other workers are running).
    :raises NothingFits: when every one of the 50 x ``n_trials`` configurations drawn was
        over ``settings.max_params``.
    """
    metric, direction = OBJECTIVES[settings.objective]
    name = study_name(model, treatment, inputs, settings.objective)
    study, created = open_study(storage, name, direction)
    _check_settings(
        study, recorded_settings(model, treatment, inputs, settings, train), storage, created
    )
    shape = model_input_shape(inputs, settings.preprocessing, train.channels)
    owner = process_owner()
    oversized: list[int] = []  # parameters of this call's draws over the budget
    lost: list[int] = []  # this call's trials that another worker failed under it
    drawn = [0]  # trials this call started

    def objective(trial: optuna.Trial) -> float:
        try:
            return trial_value(trial)
        except optuna.exceptions.UpdateFinishedTrialError:  # failed by another worker
            lost.append(trial.number)
            raise FailedElsewhere(trial.number) from None

    def trial_value(trial: optuna.Trial) -> float:
        interrupted()
        drawn[0] += 1
        # who runs it, first: a later run on this host, or this command when its worker
        # process dies, fails it if this process dies mid-trial
        storage.set_trial_system_attr(trial._trial_id, OWNER, owner)
        trials = study.get_trials(deepcopy=False)
        try:
            slot = claim_slot(trials, trial.number, n_trials, trial.user_attrs.get(SLOT))
        except Surplus as why:  # another worker took the last slot first
            trial.set_user_attr("surplus", True)
            raise optuna.TrialPruned(str(why)) from None
        trial.set_user_attr(SLOT, slot)
        trial.set_user_attr("worker", worker_id())
        # the draw depends on the slot only (:mod:`classifiers.slots`)
        study.sampler = slot_sampler(
            settings.seed,
            slot,
            attempt(trials, trial.number, slot),
            default_params(model),
            uncounted(trials),
        )
        params = search_space(model, trial)
        # as the model takes them (they may differ from trial.params)
        trial.set_user_attr("params", params)
        size = over_budget(model, params, shape, settings.max_params)
        if size is not None:
            oversized.append(size)
            trial.set_user_attr("over_budget", True)
            raise optuna.TrialPruned(f"{size} parameters, over the budget of {settings.max_params}")
        spec = RunSpec(
            model,
            treatment,
            inputs,
            params,
            settings.epochs,
            settings.preprocessing,
            settings.seed,
            device,
        )
        scores: list[float] = []
        undefined: list[int] = []

        def on_fold(i: int, metrics: dict[str, Any]) -> None:
            scores.append(float(metrics[metric]))
            trial.set_user_attr("fold_scores", scores)
            if metric in undefined_metrics(metrics["confusion"]):
                undefined.append(i)
                trial.set_user_attr(UNDEFINED_FOLDS, undefined)
            trial.report(float(np.mean(scores)), i)
            if trial.should_prune():
                raise optuna.TrialPruned()

        result = cross_validate(
            train, spec, settings.folds, on_fold=on_fold, estimator_cls=estimator_cls
        )
        trial.set_user_attr("cv", result.per_fold())
        trial.set_user_attr("train_seconds", result.train_seconds)
        trial.set_user_attr("wall_seconds", result.wall_seconds)
        trial.set_user_attr("n_train", result.n_train)
        trial.set_user_attr("n_val", result.n_val)
        return float(np.mean(scores))

    def report(study: optuna.Study, trial: optuna.trial.FrozenTrial) -> None:
        interrupted()
        if not any(trial.user_attrs.get(k) for k in UNCOUNTED):
            # a collection takes a sizeable part of a second with torch loaded: only after a
            # trial that trained (Optuna's gc_after_trial would run it after every draw)
            gc.collect()
            if progress is not None:
                progress(_progress_line(study, trial, metric))
        if not slot_state(study.get_trials(deepcopy=False), n_trials).startable:
            study.stop()  # full, or the last slots are held by trials running elsewhere

    state = slot_state(study.get_trials(deepcopy=False), n_trials)
    if state.startable:
        started = time.perf_counter()
        # over-budget draws cost no training; the bound only ends a budget nothing fits
        bound = None if settings.max_params is None else 50 * n_trials
        with _noticed_interrupts() as interrupted:
            while bound is None or drawn[0] < bound:
                try:
                    study.optimize(
                        objective,
                        n_trials=None if bound is None else bound - drawn[0],
                        callbacks=[report],
                    )
                    break
                except ValueError:  # Optuna's "Cannot tell a FAIL trial." after FailedElsewhere
                    if not lost:
                        raise
                if progress is not None:
                    progress(
                        f"[{name}] trial {lost[-1]} was failed by another worker, which took it "
                        "for a dead worker's (no heartbeat from here for the grace period: this "
                        "process paused, or out of reach of the database); it runs again on the "
                        "worker that takes its retry; going on"
                    )
                lost.clear()
                if not slot_state(study.get_trials(deepcopy=False), n_trials).startable:
                    break
        if bound is not None and len(oversized) >= bound:
            raise NothingFits(
                f"no configuration of {model} fits within --max-params {settings.max_params}: "
                f"{len(oversized)} draws from its search space were all over it (the smallest "
                f"has {min(oversized)} parameters); raise --max-params, or pass 0 for no budget"
            )
        if progress is not None:
            progress(
                f"[{name}] {n_finished(study)} finished trials, {time.perf_counter() - started:.1f}s"
            )
    elif progress is not None:
        if state.complete:
            more = state.finished - n_trials
            progress(
                f"[{name}] already holds {state.finished} finished trials; nothing to run"
                + (f" (the report takes slots 0 to {n_trials - 1}: {more} more were searched "
                   "before)" if more > 0 else "")
            )  # fmt: skip
        else:
            progress(
                f"[{name}] {state.finished} finished, {state.running} running elsewhere: "
                "no free slot here"
            )
    return study


def best_trial(study: optuna.Study, n_trials: int | None = None) -> optuna.trial.FrozenTrial:
    """The best complete trial of a study (the first of equal ones).

    :param n_trials: choose among the slots ``0 .. n_trials - 1`` only: a study searched
        with more trials than asked now holds those of an ``n_trials`` study, the same
        configurations, and more (None: every slot).
    :raises ValueError: when the study has no such complete trial.
    """
    complete = [
        t for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
        if counted(t) and (n_trials is None or t.user_attrs.get(SLOT, 0) < n_trials)
    ]  # fmt: skip
    if not complete:
        raise ValueError(
            f"study {study.study_name!r} has no complete trial to choose a configuration from"
        )
    pick = max if study.direction == optuna.study.StudyDirection.MAXIMIZE else min
    return pick(complete, key=lambda t: t.value)
