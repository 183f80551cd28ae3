"""Many workers on one storage: a real PostgreSQL server, real worker processes, real SIGKILLs."""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import signal
import time

import optuna
import pytest
import torch
from optuna.trial import TrialState

from classifiers.search import Heartbeat, SearchSettings, n_finished, open_storage, search, worker_id
from classifiers.slots import counted
from classifiers.study import StudyConfig, run_study
from classifiers.workers import WorkerJob, run_workers, work
from tests.postgres import postgres  # noqa: F401  (the fixture)
from tests.test_cv_data import learnable_dataset
from tests.test_search import Interrupted

torch.set_num_threads(1)
optuna.logging.set_verbosity(optuna.logging.WARNING)

PRE = {"segments": 8, "clean": False}
NAME = "mlp-original-ft-mounted_precision"


@pytest.fixture(scope="module")
def dataset():
    return learnable_dataset((36, 14, 10))


def _numbers(study: optuna.Study) -> list[int]:
    return [t.number for t in study.get_trials(deepcopy=False)]


def test_two_workers_fill_one_study_to_exactly_its_target(postgres, dataset, tmp_path):  # noqa: F811
    url = postgres.database()
    settings = SearchSettings(folds=2, epochs=4, preprocessing=PRE, seed=1)
    job = WorkerJob(dataset, (("mlp", "original", "ft"),), 8, settings, url, str(tmp_path), poll=0.5)
    lines: list[str] = []
    stats = run_workers(job, 2, lines.append, monitor=1.0)
    assert [s.exitcode for s in stats] == [0, 0] and [s.threads for s in stats] == [1, 1]
    study = optuna.load_study(study_name=NAME, storage=url)
    assert n_finished(study) == 8
    numbers = _numbers(study)
    assert len(numbers) == len(set(numbers))
    kept = [t for t in study.trials if counted(t)]
    assert sorted(t.user_attrs["slot"] for t in kept) == list(range(8))
    # both processes trained: the trials name two workers, and each counted its own
    assert len({t.user_attrs["worker"] for t in kept}) == 2
    assert all(s.trials > 0 for s in stats) and sum(s.trials for s in stats) == 8
    assert "searches done" in lines[-1] and "8/8 trials" in lines[-1]
    # a worker joining with other settings is refused, naming the difference
    other = SearchSettings(folds=3, epochs=4, preprocessing=PRE, seed=1)
    with pytest.raises(ValueError, match="folds: stored 2, asked 3"):
        search(dataset.train_test_split()[0], "mlp", "original", "ft", 8, open_storage(url, tmp_path), other, None)


def _running_trial_of(url: str, pid: int, timeout: float = 120.0) -> optuna.trial.FrozenTrial:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            study = optuna.load_study(study_name=NAME, storage=url)
        except KeyError:
            study = None
        if study is not None:
            for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
                if t.user_attrs.get("worker") == worker_id(pid) and "params" in t.user_attrs:
                    return t
        time.sleep(0.2)
    raise AssertionError("the worker started no trial")


def test_a_killed_workers_trial_is_failed_by_the_heartbeat_and_run_again(postgres, dataset, tmp_path):  # noqa: F811
    url = postgres.database()
    settings = SearchSettings(folds=2, epochs=30, preprocessing=PRE, seed=2)
    job = WorkerJob(
        dataset, (("mlp", "original", "ft"),), 2, settings, url, str(tmp_path),
        heartbeat=Heartbeat(interval=1, grace=3), device="cpu", poll=0.5,
    )  # fmt: skip
    proc = mp.get_context("spawn").Process(target=work, args=(job, 0, "cpu", None))
    proc.start()
    victim = _running_trial_of(url, proc.pid)
    os.kill(proc.pid, signal.SIGKILL)  # mid-trial: no chance to tell the storage anything
    proc.join()
    assert proc.exitcode == -signal.SIGKILL

    lines: list[str] = []
    stats = work(job, 1, "cpu", lines.append)  # waits out the grace period, then retries
    study = optuna.load_study(study_name=NAME, storage=url)
    killed = study.trials[victim.number]
    assert killed.state == TrialState.FAIL
    retries = [t for t in study.trials if t.system_attrs.get("failed_trial") == victim.number]
    assert len(retries) == 1 and retries[0].state in (TrialState.COMPLETE, TrialState.PRUNED)
    assert retries[0].params == killed.params and retries[0].user_attrs["slot"] == killed.user_attrs["slot"]
    assert retries[0].user_attrs["worker"] == worker_id()
    assert n_finished(study) == 2 and stats.trials == 2
    numbers = _numbers(study)
    assert len(numbers) == len(set(numbers))
    assert any("waiting for trials running on other workers" in line for line in lines)


def _report_body(out) -> str:
    text = (out / "report.md").read_text()
    return text.split("## Mounted precision", 1)[1]  # the header names the storage and wall time


def test_a_study_resumed_from_postgres_reports_as_an_uninterrupted_one(postgres, dataset, tmp_path):  # noqa: F811
    config = StudyConfig(
        models=("mlp",), treatments=("original",), inputs=("ft",), trials=3, folds=2, epochs=2,
        preprocessing=PRE, seed=4,
    )  # fmt: skip
    whole = postgres.database()
    first = run_study(dataset, config, tmp_path / "whole", whole, progress=None)

    broken = postgres.database()
    # a Ctrl-C in the first fold of the second trial, then the same command again
    Interrupted.fits, Interrupted.stop_at = 0, 3
    with pytest.raises(KeyboardInterrupt):
        search(
            dataset.train_test_split()[0], "mlp", "original", "ft", 3,
            open_storage(broken, tmp_path), config.settings, None, Interrupted,
        )  # fmt: skip
    study = optuna.load_study(study_name=NAME, storage=broken)
    assert [t.state for t in study.trials] == [TrialState.COMPLETE, TrialState.FAIL]
    again = run_study(dataset, config, tmp_path / "resumed", broken, progress=None)

    study = optuna.load_study(study_name=NAME, storage=broken)
    assert n_finished(study) == 3 and len(study.trials) == 4
    assert again == first
    assert json.loads((tmp_path / "resumed" / "results.json").read_text()) == first
    assert _report_body(tmp_path / "resumed") == _report_body(tmp_path / "whole")
