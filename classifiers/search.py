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
from optuna.storages import BaseStorage
from optuna.trial import TrialState

from classifiers.cv import RunSpec, cross_validate
from classifiers.estimator import TimeSeriesClassifier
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


def _check_settings(
    study: optuna.Study, recorded: dict[str, Any], wait: float = SETTINGS_WAIT
) -> None:
    attrs = study.user_attrs
    if not attrs:
        for key, value in recorded.items():
            study.set_user_attr(key, value)
        return
    # the worker that created the study writes its settings one key at a time: wait for them
    deadline = time.monotonic() + wait
    while not recorded.keys() <= attrs.keys() and time.monotonic() < deadline:
        time.sleep(0.05)
        attrs = study.user_attrs
    refuse_other_settings(study, recorded)


#: User attribute of a study: the heartbeat interval its workers beat at (database servers).
HEARTBEAT = "heartbeat"


def _check_heartbeat(study: optuna.Study, storage: BaseStorage) -> None:
    """Record the heartbeat a database server's workers beat at, and refuse another: a
    worker whose grace is shorter than another's interval fails that one's live trials as
    stale, and the work is done twice (a storage without heartbeats records nothing)."""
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


def process_owner(pid: int | None = None) -> dict[str, Any]:
    """The host, pid and start of a process (default: this one), recorded on the trials it runs."""
    pid = pid or os.getpid()
    return {"host": socket.gethostname(), "pid": pid, "start": _process_start(pid)}


def owner_gone(owner: Any) -> bool:
    """Whether the process that ``owner`` (from :func:`process_owner`) names has ended: only
    a process of this host can be told (False for another host's, or no owner)."""
    if not isinstance(owner, dict) or owner.get("host") != socket.gethostname():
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


class _QuietInterrupt(logging.Filter):
    """Drops Optuna's warnings about a trial failed by Ctrl-C (its whole traceback, then its
    value): the command says in one line what an interrupt kept."""

    def __init__(self) -> None:
        super().__init__()
        self.dropped: str | None = None

    def filter(self, record: logging.LogRecord) -> bool:
        text = record.getMessage()
        if record.exc_info and isinstance(record.exc_info[1], KeyboardInterrupt):
            self.dropped = text.split(" failed", 1)[0] + " failed with value"
            return False
        if self.dropped and text.startswith(self.dropped):
            self.dropped = None
            return False
        return True


logging.getLogger("optuna.study._optimize").addFilter(_QuietInterrupt())


@contextlib.contextmanager
def _noticed_interrupts() -> Iterator[Callable[[], None]]:
    """Ctrl-C that lands while a garbage collection runs a finaliser (SQLAlchemy's, torch's:
    one runs after every trial) is printed as "Exception ignored" and lost, and the search
    would go on. Here the SIGINT handler also records it, and the check this yields raises
    it again (call it at each trial); the lost one is not printed. Only in the main thread
    with Python's own handler in place (an ignored SIGINT stays ignored).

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


def _progress_line(study: optuna.Study, trial: optuna.trial.FrozenTrial) -> str:
    folds = trial.user_attrs.get("fold_scores", [])
    value = f"{trial.value:.4f}" if trial.value is not None else "-"
    secs = trial.duration.total_seconds() if trial.duration else 0.0
    params = ", ".join(
        f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in trial.params.items()
    )
    return (
        f"[{study.study_name}] trial {trial.number} {trial.state.name.lower()} "
        f"mean={value} folds=[{', '.join(f'{s:.3f}' for s in folds)}] {secs:.1f}s  {params}"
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
    (``cv``), fold scores, model parameters and training times as user attributes.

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
    study = optuna.create_study(
        storage=storage,
        study_name=name,
        direction=direction,
        pruner=optuna.pruners.MedianPruner(n_startup_trials=5, n_warmup_steps=1),
        load_if_exists=True,
    )
    _check_settings(study, recorded_settings(model, treatment, inputs, settings, train))
    _check_heartbeat(study, storage)
    shape = model_input_shape(inputs, settings.preprocessing, train.channels)
    oversized: list[int] = []  # parameters of this call's draws over the budget

    def objective(trial: optuna.Trial) -> float:
        interrupted()
        trials = study.get_trials(deepcopy=False)
        try:
            slot = claim_slot(trials, trial.number, n_trials, trial.user_attrs.get(SLOT))
        except Surplus as why:  # another worker took the last slot first
            trial.set_user_attr("surplus", True)
            raise optuna.TrialPruned(str(why)) from None
        trial.set_user_attr(SLOT, slot)
        trial.set_user_attr("worker", worker_id())
        # who runs it: a later run on this host fails it if this process dies mid-trial
        storage.set_trial_system_attr(trial._trial_id, OWNER, process_owner())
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

        def on_fold(i: int, metrics: dict[str, Any]) -> None:
            scores.append(float(metrics[metric]))
            trial.set_user_attr("fold_scores", scores)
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
                progress(_progress_line(study, trial))
        if not slot_state(study.get_trials(deepcopy=False), n_trials).startable:
            study.stop()  # full, or the last slots are held by trials running elsewhere

    state = slot_state(study.get_trials(deepcopy=False), n_trials)
    if state.startable:
        started = time.perf_counter()
        # over-budget draws cost no training; the bound only ends a budget nothing fits
        bound = None if settings.max_params is None else 50 * n_trials
        with _noticed_interrupts() as interrupted:
            study.optimize(objective, n_trials=bound, callbacks=[report])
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
