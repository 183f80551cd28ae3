"""Many workers on one storage: a real PostgreSQL server, real worker processes, real SIGKILLs."""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import signal
import sys
import time

import optuna
import pytest
import torch
from optuna.trial import TrialState

from classifiers.estimator import TimeSeriesClassifier
from classifiers.models import MODELS
from classifiers.placement import threads_per_worker, torch_threads, worker_device
from classifiers.progress import format_seconds, progress_line
from classifiers.search import (
    OWNER,
    SearchSettings,
    n_finished,
    owner_gone,
    process_owner,
    search,
    worker_id,
)
from classifiers.slots import counted
from classifiers.storage import Heartbeat, open_storage
from classifiers.study import StudyConfig, prepare, run_study
from classifiers.workers import (
    WorkerJob,
    check_parallel_storage,
    fail_dead_trials,
    run_workers,
    start_method,
    work,
)
from tests.support.learnable import learnable_dataset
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


def test_two_workers_fill_one_study_to_exactly_its_target(postgres, dataset, tmp_path):
    url = postgres.database()
    settings = SearchSettings(folds=2, epochs=3, preprocessing=PRE, seed=1)
    job = WorkerJob(
        dataset, (("mlp", "original", "ft"),), 6, settings, url, str(tmp_path), poll=0.5
    )
    # a worker process, and a second worker (as on another machine) joining while its
    # first trial runs: both fill the study at once
    proc = mp.get_context("spawn").Process(target=work, args=(job, 0, "cpu", None))
    proc.start()
    _running_trial_of(url, proc.pid)
    lines: list[str] = []
    here = work(job, 1, "cpu", lines.append)
    proc.join()
    assert proc.exitcode == 0
    study = optuna.load_study(study_name=NAME, storage=url)
    assert n_finished(study) == 6
    numbers = _numbers(study)
    assert len(numbers) == len(set(numbers))
    kept = [t for t in study.trials if counted(t)]
    assert sorted(t.user_attrs["slot"] for t in kept) == list(range(6))
    workers = [t.user_attrs["worker"] for t in kept]
    assert len(set(workers)) == 2 and here.trials == workers.count(worker_id()) > 0
    # a worker joining with other settings is refused, naming the difference
    other = SearchSettings(folds=3, epochs=3, preprocessing=PRE, seed=1)
    with pytest.raises(ValueError, match="folds: stored 2, asked 3"):
        search(
            dataset.train_test_split()[0],
            "mlp",
            "original",
            "ft",
            6,
            open_storage(url, tmp_path),
            other,
            None,
        )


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


def test_a_killed_workers_trial_is_failed_by_the_heartbeat_and_run_again(
    postgres, dataset, tmp_path
):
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
    assert (
        retries[0].params == killed.params
        and retries[0].user_attrs["slot"] == killed.user_attrs["slot"]
    )
    assert retries[0].user_attrs["worker"] == worker_id()
    assert n_finished(study) == 2 and stats.trials == 2
    numbers = _numbers(study)
    assert len(numbers) == len(set(numbers))
    assert any("waiting for trials running on other workers" in line for line in lines)


def _report_body(out) -> str:
    text = (out / "report.md").read_text()
    return text.split("## Mounted precision", 1)[1]  # the header names the storage and wall time


def test_a_study_resumed_from_postgres_reports_as_an_uninterrupted_one(postgres, dataset, tmp_path):
    config = StudyConfig(
        models=("mlp",), treatments=("original",), inputs=("ft",), trials=3, folds=2, epochs=2,
        preprocessing=PRE, seed=4,
    )  # fmt: skip
    whole = postgres.database()
    first = run_study(dataset, config, tmp_path / "whole", whole, progress=None)

    broken = postgres.database()
    # a Ctrl-C in the first fold of the second trial, then the same command again
    Interrupted.fits, Interrupted.stop_at = 0, 3
    settings = prepare(dataset, config, None)[0].settings  # resolved, as run_study does
    with pytest.raises(KeyboardInterrupt):
        search(
            dataset.train_test_split()[0], "mlp", "original", "ft", 3,
            open_storage(broken, tmp_path), settings, None, Interrupted,
        )  # fmt: skip
    study = optuna.load_study(study_name=NAME, storage=broken)
    assert [t.state for t in study.trials] == [TrialState.COMPLETE, TrialState.FAIL]
    again = run_study(dataset, config, tmp_path / "resumed", broken, progress=None)

    study = optuna.load_study(study_name=NAME, storage=broken)
    assert n_finished(study) == 3 and len(study.trials) == 4
    assert again == first
    assert json.loads((tmp_path / "resumed" / "results.json").read_text()) == first
    assert _report_body(tmp_path / "resumed") == _report_body(tmp_path / "whole")


def test_two_workers_share_a_journal_file_without_a_server(dataset, tmp_path):
    settings = SearchSettings(folds=2, epochs=1, preprocessing=PRE, seed=5)
    grid = (("mlp", "original", "ft"), ("cnn", "original", "ft"))
    job = WorkerJob(
        dataset, grid, 3, settings, f"journal:{tmp_path / 'j.log'}", str(tmp_path), poll=0.5
    )
    lines: list[str] = []
    stats = run_workers(job, 2, lines.append, monitor=1.0)
    assert [s.exitcode for s in stats] == [0, 0] and [s.threads for s in stats] == [1, 1]
    assert sum(s.trials for s in stats) == 6
    assert "searches done" in lines[-1] and "6/6 trials" in lines[-1]
    storage = open_storage(job.storage, tmp_path)
    for model in ("mlp", "cnn"):
        study = optuna.load_study(
            study_name=f"{model}-original-ft-mounted_precision", storage=storage
        )
        assert n_finished(study) == 3 and len(set(_numbers(study))) == len(study.trials)


def test_only_one_thread_cpu_workers_are_forked():
    fork = "fork" if sys.platform.startswith("linux") else "spawn"
    assert start_method(["cpu", "cpu"], 1) == fork
    assert start_method(["cpu", "cpu"], 2) == "spawn"  # torch's OpenMP pool does not survive a fork
    assert start_method(["cpu", "cuda:0"], 1) == "spawn"


@pytest.mark.skipif("fork" not in mp.get_all_start_methods(), reason="no fork here")
def test_a_forked_worker_leaves_its_parents_database_connections_alone(tmp_path):
    storage = open_storage(f"sqlite:///{tmp_path / 'x.db'}", tmp_path)
    optuna.create_study(study_name=NAME, storage=storage)
    parent_pool = id(storage.engine.pool)
    ctx = mp.get_context("fork")
    answers = ctx.Queue()

    def child() -> None:  # the parent's engine as the child inherited it, and used there
        answers.put((id(storage.engine.pool), [s.study_name for s in storage.get_all_studies()]))

    proc = ctx.Process(target=child)
    proc.start()
    proc.join(timeout=60)
    assert proc.exitcode == 0
    child_pool, names = answers.get(timeout=5)
    assert child_pool != parent_pool and names == [NAME]  # a pool of its own, connected anew
    assert id(storage.engine.pool) == parent_pool
    assert [s.study_name for s in storage.get_all_studies()] == [NAME]  # still usable here


def test_sqlite_is_refused_for_several_workers(dataset, tmp_path):
    job = WorkerJob(dataset, (("mlp", "original", "ft"),), 1, SearchSettings(), None, str(tmp_path))
    with pytest.raises(ValueError, match="cannot share SQLite.*journal:.*postgresql://"):
        run_workers(job, 2, None)
    with pytest.raises(ValueError, match="cannot share SQLite"):
        check_parallel_storage(f"sqlite:///{tmp_path / 'x.db'}", 3)
    check_parallel_storage(None, 1)
    check_parallel_storage("journal:x.log", 2)


def test_each_worker_gets_a_device_and_a_share_of_the_cores():
    assert [worker_device("auto", i, 0) for i in range(3)] == ["cpu"] * 3
    assert [worker_device("auto", i, 2) for i in range(3)] == ["cuda:0", "cuda:1", "cuda:0"]
    assert [worker_device("cuda", i, 4) for i in range(2)] == ["cuda:0", "cuda:1"]
    assert worker_device("cuda:1", 0, 2) == "cuda:1" and worker_device("cpu", 5, 8) == "cpu"
    with pytest.raises(ValueError, match="no CUDA device is visible"):
        worker_device("cuda", 0, 0)
    with pytest.raises(ValueError, match="1 CUDA device"):
        worker_device("cuda:1", 0, 1)
    with pytest.raises(ValueError, match="unknown device 'tpu'"):
        worker_device("tpu", 0, 1)
    assert threads_per_worker(1, 2) == 2 and threads_per_worker(2, 2) == 1
    assert threads_per_worker(3, 2) == 1 and threads_per_worker(4, 16) == 4


def test_torch_threads_holds_for_the_block_and_restores_after_it_even_on_an_error():
    before = torch.get_num_threads()
    outer = before + 1
    torch.set_num_threads(outer)
    try:
        with torch_threads(1):
            assert torch.get_num_threads() == 1
        assert torch.get_num_threads() == outer
        with pytest.raises(KeyError), torch_threads(1):
            raise KeyError("inside")
        assert torch.get_num_threads() == outer
        with pytest.raises(ValueError, match="at least one thread, got 0"), torch_threads(0):
            pass
        assert torch.get_num_threads() == outer
    finally:
        torch.set_num_threads(before)


@pytest.mark.parametrize("model", list(MODELS))
def test_every_model_trains_on_the_device_it_is_given(model):
    x = torch.randn(24, 8, 3).numpy()
    y = [0, 1, 2] * 8
    clf = TimeSeriesClassifier(model, epochs=1, device="cpu").fit(x, y)
    assert {p.device.type for p in clf.model_.parameters()} == {"cpu"}
    if torch.cuda.is_available():
        clf = TimeSeriesClassifier(model, epochs=1, device="cuda").fit(x, y)
        assert {p.device.type for p in clf.model_.parameters()} == {"cuda"}
    else:
        with pytest.raises(ValueError, match="CUDA device"):
            TimeSeriesClassifier(model, epochs=1, device="cuda").fit(x, y)


def test_progress_lines():
    assert format_seconds(95) == "1 min 35 s" and format_seconds(3725) == "1 h 02 min"
    assert progress_line(12, 30, 2, 100.0) == (
        "progress: 12/30 trials (40 %), elapsed 1 min 40 s, remaining about 3 min 00 s"
    )
    assert progress_line(2, 30, 2, 5.0).endswith("known after the first trial")
    assert progress_line(30, 30, 0, 5.0).endswith("searches done")


def test_study_command_estimates_searches_and_reports_in_separate_steps(tmp_path):
    from typer.testing import CliRunner

    from agents.cli import app
    from collar_gym.data import write_dataset

    data = write_dataset(learnable_dataset((36, 14, 10), seed=2), tmp_path / "data")
    out = tmp_path / "out"
    base = ["study", "--models", "mlp,cnn", "--treatments", "original", "--trials", "2", "--folds", "2",
            "--epochs", "1", "--segments", "8", "--data", str(data), "--out", str(out)]  # fmt: skip
    run = CliRunner()

    refused = run.invoke(app, [*base, "--workers", "2"])
    assert refused.exit_code == 2 and "cannot share SQLite" in refused.output

    estimate = run.invoke(app, [*base, "--estimate", "--workers", "2", "--machines", "2"])
    assert estimate.exit_code == 0, estimate.output
    assert (
        "[estimate] mlp: one fold" in estimate.output
        and "[estimate] cnn: one fold" in estimate.output
    )
    assert "| workers per machine | 1 machine | 2 machines |" in estimate.output
    assert "| 2 |" in estimate.output and not out.exists()  # nothing ran

    storage = ["--storage", f"journal:{tmp_path / 'studies.log'}"]
    early = run.invoke(app, [*base, *storage, "--report-only"])
    assert (
        early.exit_code == 2 and "cannot report before every study holds its trials" in early.output
    )
    searched = run.invoke(app, [*base, *storage, "--search-only"], catch_exceptions=False)
    assert searched.exit_code == 0 and "progress: 4/4 trials" in searched.output
    assert not (out / "report.md").exists()
    reported = run.invoke(app, [*base, *storage, "--report-only"], catch_exceptions=False)
    assert reported.exit_code == 0 and "] trial " not in reported.output
    assert len(json.loads((out / "results.json").read_text())["runs"]) == 2


def test_the_running_trials_of_a_crashed_local_worker_are_failed_and_queued_again(tmp_path):
    # the journal storage has no heartbeat: the parent fails what its dead children ran
    job = WorkerJob(None, (("mlp", "original", "ft"),), 2, SearchSettings(), f"journal:{tmp_path / 'j.log'}", str(tmp_path))  # fmt: skip
    storage = open_storage(job.storage, tmp_path)
    study = optuna.create_study(study_name=NAME, storage=storage)
    owners = [{**process_owner(), "pid": pid} for pid in (1, 2)]
    for who in owners:
        trial = study.ask({"x": optuna.distributions.FloatDistribution(0, 1)})
        storage.set_trial_system_attr(trial._trial_id, OWNER, who)
        trial.set_user_attr("slot", len(study.trials) - 1)
    assert fail_dead_trials(job, storage, owners[:1]) == 1
    states = [t.state for t in study.get_trials()]
    assert states == [TrialState.FAIL, TrialState.RUNNING, TrialState.WAITING]
    retry = study.trials[2]
    assert retry.params == study.trials[0].params and retry.user_attrs["slot"] == 0


def test_a_rerun_fails_the_trial_a_killed_run_left_running_and_reports(dataset, tmp_path):
    # a run killed with SIGKILL mid-trial leaves its trial running; the journal has no
    # heartbeat, so only the owner recorded on the trial tells the next run it is dead
    config = StudyConfig(
        models=("mlp",), treatments=("original",), inputs=("ft",), trials=1, folds=2, epochs=1,
        preprocessing=PRE,
    )  # fmt: skip
    url = f"journal:{tmp_path / 'j.log'}"
    killed = mp.get_context("fork").Process(target=time.sleep, args=(60,))
    killed.start()
    storage = open_storage(url, tmp_path)
    search(dataset.train_test_split()[0], "mlp", "original", "ft", 0, storage,
           prepare(dataset, config, None)[0].settings, None)  # fmt: skip
    study = optuna.load_study(study_name=NAME, storage=storage)
    trial = study.ask()
    trial.set_user_attr("slot", 0)
    trial.set_user_attr("worker", worker_id(killed.pid))
    owner = process_owner(killed.pid)
    storage.set_trial_system_attr(trial._trial_id, OWNER, owner)
    assert not owner_gone(owner)
    os.kill(killed.pid, signal.SIGKILL)
    killed.join()
    # only a process of this host that is gone: a live one, or another host's, is kept
    assert owner_gone(owner) and not owner_gone(process_owner())
    assert not owner_gone({**owner, "host": "elsewhere"})
    lines: list[str] = []
    run_study(dataset, config, tmp_path, url, progress=lines.append)
    assert any(
        f"failed 1 trial(s) left running by processes of this host that are gone (a killed run): "
        f"{NAME}#0 ({worker_id(killed.pid)})" in line
        for line in lines
    ), lines
    states = [t.state for t in optuna.load_study(study_name=NAME, storage=storage).trials]
    assert states == [TrialState.FAIL, TrialState.COMPLETE]
    assert (tmp_path / "results.json").exists()
