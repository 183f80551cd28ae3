"""The study at scale: workers that start a study at the same moment, processes of other
containers on one host name, a trial failed under its live worker, undefined metrics."""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import optuna
import pytest
import torch
from optuna.storages import JournalStorage, RetryHeartbeatStaleTrialCallback
from optuna.storages.journal import JournalFileBackend
from optuna.trial import TrialState

from classifiers.estimator import TimeSeriesClassifier
from classifiers.metrics import task_metrics, undefined_metrics
from classifiers.report_tables import UNDEFINED_MARK, UNDEFINED_NOTE, table2
from classifiers.search import (
    OWNER,
    SearchSettings,
    n_finished,
    owner_gone,
    process_owner,
    search,
    study_name,
    worker_id,
)
from classifiers.storage import open_storage
from classifiers.workers import WorkerJob, fail_dead_trials, fail_orphaned_trials
from tests.support.learnable import learnable_dataset
from tests.test_workers import NAME, PRE

torch.set_num_threads(1)
optuna.logging.set_verbosity(optuna.logging.WARNING)


@pytest.fixture(scope="module")
def train():
    return learnable_dataset((36, 14, 10)).train_test_split()[0]


class SlowAttrs(JournalStorage):
    """A real journal storage whose study attributes take a while to write (a busy server)."""

    def set_study_user_attr(self, study_id, key, value):
        time.sleep(0.05)
        super().set_study_user_attr(study_id, key, value)


def test_two_workers_creating_one_study_at_once_keep_one_record_and_refuse_the_other(
    tmp_path, train
):
    # two machines started on a new study at the same moment, one with another --seed: both
    # saw no settings, both wrote theirs key by key, and the study went on with a mix of them
    path = str(tmp_path / "j.log")
    seeds, errors, barrier = (1, 2), {}, threading.Barrier(2)

    def worker(seed: int) -> None:
        storage = SlowAttrs(JournalFileBackend(path))
        barrier.wait()
        try:
            search(train, "mlp", "original", "ft", 0, storage,
                   SearchSettings(folds=2, epochs=1, preprocessing=PRE, seed=seed), None)  # fmt: skip
        except ValueError as err:
            errors[seed] = str(err)

    threads = [threading.Thread(target=worker, args=(s,)) for s in seeds]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(errors) == 1, errors  # exactly one is refused ...
    (refused,) = errors
    (kept,) = set(seeds) - {refused}
    assert f"seed: stored {kept}, asked {refused}" in errors[refused]
    study = optuna.load_study(
        study_name=study_name("mlp", "original", "ft", "mounted_precision"),
        storage=JournalStorage(JournalFileBackend(path)),
    )
    assert study.user_attrs["seed"] == kept  # ... and the record is the other's, whole


def test_a_study_whose_creator_wrote_no_settings_is_refused_saying_so(tmp_path, train, monkeypatch):
    # its creator stopped between creating it and recording its settings
    monkeypatch.setattr("classifiers.search.SETTINGS_WAIT", 0.2)
    storage = JournalStorage(JournalFileBackend(str(tmp_path / "j.log")))
    name = study_name("mlp", "original", "ft", "mounted_precision")
    optuna.create_study(study_name=name, storage=storage)
    settings = SearchSettings(folds=2, epochs=1, preprocessing=PRE)
    with pytest.raises(ValueError, match=f"{name}' in this storage records no settings .*"
                       f"optuna delete-study --study-name {name}"):  # fmt: skip
        search(train, "mlp", "original", "ft", 0, storage, settings, None)


def _in_another_pid_namespace():
    """A live process of another container of this host: its own pid namespace (``unshare``,
    root only), the same host name; yields its :func:`process_owner` record."""
    if shutil.which("unshare") is None or os.geteuid() != 0:
        pytest.skip("needs unshare and root to start a process in another pid namespace")
    code = "import json, time; from classifiers.search import process_owner; " \
        "print(json.dumps(process_owner()), flush=True); time.sleep(60)"  # fmt: skip
    proc = subprocess.Popen(
        ["unshare", "--pid", "--fork", "--mount-proc", sys.executable, "-c", code],
        stdout=subprocess.PIPE, text=True, cwd=Path(__file__).parents[1],
    )  # fmt: skip
    try:
        yield json.loads(proc.stdout.readline())
    finally:
        proc.kill()
        proc.wait()


@pytest.fixture
def other_container():
    yield from _in_another_pid_namespace()


def test_a_live_trial_of_another_container_with_this_host_name_is_not_failed(
    tmp_path, other_container
):
    # containers on one host (docker --network host, the same --hostname) share the host name
    # but not the pid numbers: its pid 1 is not this namespace's pid 1, so a run here failed
    # the other's live trial as a killed run's, and that worker then died on its next write
    owner = other_container
    assert owner["host"] == socket.gethostname() and owner["pid"] < 10
    assert not owner_gone(owner)
    job = WorkerJob(None, (("mlp", "original", "ft"),), 1, SearchSettings(),
                    f"journal:{tmp_path / 'j.log'}", str(tmp_path))  # fmt: skip
    storage = open_storage(job.storage, tmp_path)
    study = optuna.create_study(study_name=NAME, storage=storage)
    trial = study.ask()
    storage.set_trial_system_attr(trial._trial_id, OWNER, owner)
    assert fail_orphaned_trials(job, storage) == []
    assert study.trials[0].state == TrialState.RUNNING


def test_a_trial_of_this_machine_before_a_reboot_is_gone_and_one_of_another_machine_is_not():
    me = process_owner()
    assert not owner_gone(me)
    # a power cut: the same machine, another boot; every process of the old one has ended
    assert owner_gone({**me, "boot": "an-earlier-boot"})
    # a clone with this host name (and perhaps this boot's pid numbers) is another machine
    assert not owner_gone({**me, "machine": "another-machine", "boot": "its-boot"})
    assert not owner_gone({**me, "machine": "another-machine"})


def test_a_dead_local_worker_fails_only_its_own_trials_not_a_namesake_pids(tmp_path):
    # the parent failed every running trial recorded as host:pid of its dead child, also the
    # live trial of another container's worker that has the same pid number
    dead = mp.get_context("fork").Process(target=time.sleep, args=(60,))
    dead.start()
    owner = process_owner(dead.pid)
    job = WorkerJob(None, (("mlp", "original", "ft"),), 2, SearchSettings(),
                    f"journal:{tmp_path / 'j.log'}", str(tmp_path))  # fmt: skip
    storage = open_storage(job.storage, tmp_path)
    study = optuna.create_study(study_name=NAME, storage=storage)
    for who in (owner, {**owner, "pidns": "pid:[another]", "start": "1"}):
        trial = study.ask({"x": optuna.distributions.FloatDistribution(0, 1)})
        trial.set_user_attr("worker", worker_id(dead.pid))
        trial.set_user_attr("slot", len(study.trials) - 1)
        storage.set_trial_system_attr(trial._trial_id, OWNER, who)
    os.kill(dead.pid, signal.SIGKILL)
    dead.join()
    assert fail_dead_trials(job, storage, [owner]) == 1
    states = [t.state for t in study.get_trials()]
    assert states == [TrialState.FAIL, TrialState.RUNNING, TrialState.WAITING]


class FailedElsewhere(TimeSeriesClassifier):
    """The real estimator; during its first fit another worker fails the running trial (its
    heartbeat looked stale: this machine was suspended, or the database out of reach) and
    queues it again, as :func:`optuna.storages.fail_stale_trials` does."""

    storage = None
    done = False

    def fit(self, X, y):
        cls = FailedElsewhere
        if not cls.done:
            cls.done = True
            study = optuna.load_study(study_name=NAME, storage=cls.storage)
            (running,) = study.get_trials(states=(TrialState.RUNNING,))
            cls.storage.set_trial_state_values(running._trial_id, TrialState.FAIL)
            RetryHeartbeatStaleTrialCallback(max_retry=3)(
                study, cls.storage.get_trial(running._trial_id)
            )
        return super().fit(X, y)


@pytest.mark.filterwarnings("ignore::optuna.exceptions.ExperimentalWarning")
def test_a_worker_whose_trial_another_one_failed_goes_on_with_the_next(tmp_path, train):
    # the worker died in Optuna's tell ("Cannot tell a FAIL trial."), which the command
    # printed as a bad setting and exited 2 with, leaving the rest of the grid undone
    storage = open_storage(f"journal:{tmp_path / 'j.log'}", tmp_path)
    FailedElsewhere.storage, FailedElsewhere.done = storage, False
    lines: list[str] = []
    settings = SearchSettings(folds=2, epochs=1, preprocessing=PRE)
    study = search(train, "mlp", "original", "ft", 2, storage, settings, lines.append,
                   FailedElsewhere)  # fmt: skip
    assert n_finished(study) == 2
    states = [t.state for t in study.trials]
    assert states == [TrialState.FAIL, TrialState.COMPLETE, TrialState.COMPLETE], states
    assert study.trials[1].params == study.trials[0].params  # the retry, run here
    assert any("trial 0 was failed by another worker" in line for line in lines), lines


def test_undefined_metrics_are_named_from_the_confusion_matrix():
    never_mounted = [[0, 3, 1], [0, 2, 0], [0, 0, 2]]  # no "mounted" verdict
    assert undefined_metrics(never_mounted) == ["mounted_precision", "precision_mounted"]
    assert task_metrics([0, 0, 0, 0, 1, 1, 2, 2], [1, 1, 1, 2, 1, 1, 2, 2])[
        "mounted_precision"
    ] == 0.0  # fmt: skip
    no_jam = [[3, 0, 0], [1, 1, 0], [0, 0, 0]]  # a batch without jammed episodes
    assert undefined_metrics(no_jam) == ["jammed_recall", "precision_jammed", "recall_jammed"]
    assert undefined_metrics([[2, 0, 0], [0, 1, 0], [0, 0, 1]]) == []
    assert "balanced_accuracy" in undefined_metrics(np.zeros((3, 3), int))


def _run(cv_confusions, test_confusion):
    metrics = [
        {"mounted_precision": 0.0 if "mounted_precision" in undefined_metrics(c) else 0.8,
         "jammed_recall": 0.5, "confusion": c} for c in cv_confusions
    ]  # fmt: skip
    return {
        "model": "cnn", "treatment": "original", "inputs": "ft",
        "cv": {k: [m[k] for m in metrics] for k in metrics[0]},
        "test": {"mounted_precision": 0.0, "jammed_recall": 0.5, "confusion": test_confusion},
    }  # fmt: skip


def test_table2_marks_a_precision_counted_as_0_where_no_mounted_verdict_was_given():
    # a fold where the model never said "mounted" showed as a measured 0.00 precision
    fine, never = [[4, 1, 0], [1, 1, 0], [0, 1, 1]], [[0, 4, 1], [0, 2, 0], [0, 0, 2]]
    run = _run([fine, never, fine], never)
    cv, test = table2([run], "cv"), table2([run], "test")
    assert "0.53 ± 0.38 †1/3 | 0.50 ± 0.00 |" in cv and UNDEFINED_NOTE in cv
    assert "| 0.00 † | 0.50 |" in test and UNDEFINED_NOTE in test
    clean = table2([_run([fine, fine], fine)], "cv")
    assert UNDEFINED_MARK not in clean and UNDEFINED_NOTE not in clean


class NeverMounted(TimeSeriesClassifier):
    """The real estimator, whose "mounted" verdicts are turned into "not mounted"."""

    def predict(self, X):
        verdicts = super().predict(X)
        return np.where(verdicts == 0, 1, verdicts)


def test_a_trial_line_says_its_objective_was_undefined_in_a_fold(tmp_path, train):
    lines: list[str] = []
    settings = SearchSettings(folds=2, epochs=1, preprocessing=PRE)
    search(train, "mlp", "original", "ft", 1, open_storage(None, tmp_path), settings,
           lines.append, NeverMounted)  # fmt: skip
    (trial,) = [line for line in lines if "] trial 0 " in line]
    assert "mean=0.0000" in trial
    assert trial.endswith("[mounted_precision undefined (0/0) in fold 1, 2, counted as 0]")


def _open_at(go: threading.Barrier, url: str, tmp_path: Path, outcome: list[str]) -> None:
    go.wait()
    try:
        open_storage(url, tmp_path)
        outcome.append("ok")
    except ValueError as err:
        outcome.append(str(err))


# threads race on the warnings filters that open_storage sets and restores
@pytest.mark.filterwarnings("ignore::optuna.exceptions.ExperimentalWarning")
def test_workers_opening_a_fresh_postgres_database_at_once_all_open_it(postgres, tmp_path):
    # two machines started on a database just made by createdb (the README's recipe): both
    # created Optuna's tables at once and one was refused ("--storage ...: duplicate key
    # value violates unique constraint ...; expected sqlite:///PATH, ..."), 7 times in 8
    for _ in range(3):
        url, go, outcome = postgres.database(), threading.Barrier(3), []
        threads = [
            threading.Thread(target=_open_at, args=(go, url, tmp_path, outcome)) for _ in range(3)
        ]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert outcome == ["ok"] * 3, outcome
