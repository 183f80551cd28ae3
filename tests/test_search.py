"""The search: persistent Optuna studies that resume without losing finished trials."""

from __future__ import annotations

import os
import signal
import threading
import time

import optuna
import pytest
import torch

from classifiers.estimator import TimeSeriesClassifier
from classifiers.models import build_model, default_params
from classifiers.search import (
    NothingFits,
    SearchSettings,
    _check_settings,
    _noticed_interrupts,
    best_trial,
    data_fingerprint,
    n_finished,
    over_budget,
    search,
    study_name,
)
from classifiers.storage import Heartbeat, open_storage
from collar_gym.data import Dataset, Episode
from tests.support.learnable import learnable_dataset

torch.set_num_threads(1)
optuna.logging.set_verbosity(optuna.logging.WARNING)

SETTINGS = SearchSettings(folds=2, epochs=1, preprocessing={"segments": 8, "clean": False}, seed=3)


@pytest.fixture(scope="module")
def train():
    return learnable_dataset((36, 14, 10)).train_test_split()[0]


class Interrupted(TimeSeriesClassifier):
    """The real estimator, with a Ctrl-C arriving during its ``stop_at``-th fit."""

    fits = 0
    stop_at = 0

    def fit(self, X, y):
        Interrupted.fits += 1
        if Interrupted.fits == Interrupted.stop_at:
            raise KeyboardInterrupt
        return super().fit(X, y)


@pytest.mark.parametrize("kind", ["sqlite", "journal"])
def test_interrupted_study_resumes_keeping_finished_trials(tmp_path, train, kind):
    url = None if kind == "sqlite" else f"journal:{tmp_path / 'studies.log'}"
    lines: list[str] = []
    # 2 folds per trial: the 5th fit is the first fold of trial 2; stop the run there
    Interrupted.fits, Interrupted.stop_at = 0, 5
    with pytest.raises(KeyboardInterrupt):
        search(
            train,
            "mlp",
            "original",
            "ft",
            4,
            open_storage(url, tmp_path),
            SETTINGS,
            lines.append,
            Interrupted,
        )
    study = optuna.load_study(
        study_name="mlp-original-ft-mounted_precision", storage=open_storage(url, tmp_path)
    )
    before = {
        t.number: (t.params, t.value)
        for t in study.get_trials(states=(optuna.trial.TrialState.COMPLETE,))
    }
    assert sorted(before) == [0, 1]
    assert [line.split()[1:4] for line in lines] == [
        ["trial", "0", "complete"],
        ["trial", "1", "complete"],
    ]

    # a fresh process on the same storage: runs the 2 missing trials, keeps the first 2
    study = search(
        train, "mlp", "original", "ft", 4, open_storage(url, tmp_path), SETTINGS, lines.append
    )
    assert n_finished(study) == 4
    after = {t.number: (t.params, t.value) for t in study.trials if t.number in before}
    assert after == before
    new = [
        t.params
        for t in study.trials
        if t.state == optuna.trial.TrialState.COMPLETE and t.number not in before
    ]
    assert len(new) == 2 and all(p not in [v[0] for v in before.values()] for p in new)

    # all folds kept with the trial, and nothing left to run
    best = best_trial(study)
    assert len(best.user_attrs["cv"]["mounted_precision"]) == 2
    assert best.value == pytest.approx(sum(best.user_attrs["fold_scores"]) / 2)
    search(train, "mlp", "original", "ft", 4, open_storage(url, tmp_path), SETTINGS, lines.append)
    assert "nothing to run" in lines[-1]
    # asked fewer than it holds: the slots of a study of that size (the same draws), said
    assert best == study.best_trial
    first = best_trial(study, 2)
    assert first.user_attrs["slot"] < 2 and first.value == max(
        t.value for t in study.trials if t.state.name == "COMPLETE" and t.user_attrs["slot"] < 2
    )
    search(train, "mlp", "original", "ft", 2, open_storage(url, tmp_path), SETTINGS, lines.append)
    assert "the report takes slots 0 to 1: 2 more were searched before" in lines[-1]


def test_more_trials_on_the_same_storage_add_to_the_study(tmp_path, train):
    storage = open_storage(f"sqlite:///{tmp_path / 'x.db'}", tmp_path)
    search(train, "cnn", "cw", "ft", 2, storage, SETTINGS, None)
    study = search(train, "cnn", "cw", "ft", 3, storage, SETTINGS, None)
    assert n_finished(study) == 3 and study.study_name == study_name(
        "cnn", "cw", "ft", "mounted_precision"
    )


def test_task_cost_objective_minimises_the_mean_cost(tmp_path, train):
    settings = SearchSettings(
        folds=2, epochs=1, preprocessing={"segments": 8, "clean": False}, objective="task_cost"
    )
    study = search(train, "mlp", "original", "ft", 1, open_storage(None, tmp_path), settings, None)
    assert study.direction == optuna.study.StudyDirection.MINIMIZE
    trial = best_trial(study)
    assert trial.value == pytest.approx(sum(trial.user_attrs["cv"]["expected_cost"]) / 2)


def test_other_settings_on_an_existing_study_are_refused(tmp_path, train):
    storage = open_storage(None, tmp_path)
    search(train, "mlp", "original", "ft", 1, storage, SETTINGS, None)
    other = SearchSettings(folds=3, epochs=1, preprocessing={"segments": 8, "clean": False}, seed=3)
    with pytest.raises(ValueError, match="folds: stored 2, asked 3"):
        search(train, "mlp", "original", "ft", 2, storage, other, None)


def test_bad_storage_is_refused(tmp_path):
    with pytest.raises(ValueError, match="neither a URL nor journal:PATH; expected sqlite:///PATH"):
        open_storage("results.db", tmp_path)


def test_sqlite_has_no_heartbeats_and_a_database_server_has(tmp_path, postgres):
    # one process uses a SQLite file: a heartbeat there only made a rerun wait 3 beats
    assert open_storage(None, tmp_path).get_heartbeat_interval() is None
    url = postgres.database()
    server = open_storage(url, tmp_path, Heartbeat(7, 21))
    assert server.get_heartbeat_interval() == 7


def test_workers_of_one_study_beat_at_one_heartbeat(tmp_path, train, postgres):
    # a worker at --heartbeat 1 failed a live trial of one at 60 as stale and ran it again
    url = postgres.database()
    search(train, "mlp", "original", "ft", 1, open_storage(url, tmp_path, Heartbeat(60, 180)),
           SETTINGS, None)  # fmt: skip
    with pytest.raises(ValueError, match="searched with --heartbeat 60 on this storage, asked 1"):
        search(train, "mlp", "original", "ft", 2, open_storage(url, tmp_path, Heartbeat(1, 3)),
               SETTINGS, None)  # fmt: skip
    study = search(train, "mlp", "original", "ft", 2,
                   open_storage(url, tmp_path, Heartbeat(60, 180)), SETTINGS, None)  # fmt: skip
    assert n_finished(study) == 2


def test_a_budget_nothing_fits_ends_in_one_error_naming_the_draws(tmp_path, train):
    settings = SearchSettings(
        folds=2, epochs=1, preprocessing={"segments": 8, "clean": False}, max_params=10
    )
    storage = open_storage(f"journal:{tmp_path / 'j.log'}", tmp_path)
    with pytest.raises(
        NothingFits, match=r"no configuration of mlp fits within --max-params 10: 50 draws"
    ):
        search(train, "mlp", "original", "ft", 1, storage, settings, None)
    study = optuna.load_study(
        study_name=study_name("mlp", "original", "ft", "mounted_precision"), storage=storage
    )
    assert n_finished(study) == 0 and len(study.trials) == 50


def test_configurations_over_the_parameter_budget_are_redrawn_untrained(tmp_path, train):
    settings = SearchSettings(
        folds=2, epochs=1, preprocessing={"segments": 8, "clean": False}, max_params=5_000
    )
    study = search(train, "mlp", "original", "ft", 2, open_storage(None, tmp_path), settings, None)
    assert n_finished(study) == 2
    over = [t for t in study.trials if t.user_attrs.get("over_budget")]
    assert over and all(
        t.state == optuna.trial.TrialState.PRUNED and "cv" not in t.user_attrs for t in over
    )
    from classifiers.models import build_model

    for t in study.get_trials(states=(optuna.trial.TrialState.COMPLETE,)):
        assert build_model("mlp", t.user_attrs["params"], 6, 8).n_params <= 5_000


def test_over_budget_counts_the_parameters_only_against_a_budget():
    params = default_params("mlp")
    size = build_model("mlp", params, 3, 20).n_params
    assert over_budget("mlp", params, (20, 3), size - 1) == size
    assert over_budget("mlp", params, (20, 3), size) is None
    assert over_budget("mlp", params, (20, 3), None) is None
    assert over_budget("mlp", params, None, 1) is None  # lengths vary: no fixed size


def test_a_worker_waits_for_the_settings_another_one_is_writing(tmp_path):
    storage = open_storage(f"sqlite:///{tmp_path / 'x.db'}", tmp_path)
    recorded = {"model": "mlp", "folds": 3, "seed": 0}
    study = optuna.create_study(study_name="s", storage=storage)
    study.set_user_attr("model", "mlp")  # the creating worker is half-way through them

    def finish() -> None:
        time.sleep(0.3)
        study.set_user_attr("folds", 3)
        study.set_user_attr("seed", 0)

    writer = threading.Thread(target=finish)
    writer.start()
    _check_settings(optuna.load_study(study_name="s", storage=storage), recorded, storage, False)
    writer.join()
    # a record that stays incomplete, or differs, is refused after the wait, naming the field
    half = optuna.create_study(study_name="half", storage=storage)
    half.set_user_attr("model", "mlp")
    with pytest.raises(ValueError, match="folds: stored None, asked 3"):
        _check_settings(half, recorded, storage, False, wait=0.2)
    with pytest.raises(ValueError, match="seed: stored 0, asked 1"):
        _check_settings(study, {**recorded, "seed": 1}, storage, False, wait=0.2)


def test_the_data_fingerprint_sees_relabelled_and_cut_episodes():
    # a relabelled meta.csv keeps every id: the study must still know it is other data
    data = learnable_dataset((4, 2, 2))
    first = data[0]
    relabelled = Episode(first.id, "jammed" if first.outcome != "jammed" else "mounted",
                         first.signals, first.time)  # fmt: skip
    cut = Episode(first.id, first.outcome, first.signals[:-1], first.time[:-1])
    same = data_fingerprint(Dataset(list(data)))
    assert same == data_fingerprint(data)
    for changed in (relabelled, cut):
        assert data_fingerprint(Dataset([changed, *list(data)[1:]])) != same


def test_an_error_that_a_ctrl_c_caused_comes_out_as_the_interrupt():
    """Ctrl-C cut a storage commit short, and failing the trial then met "database is
    locked": that error had replaced the interrupt, and the command printed its traceback."""
    # Python's own handler, as a command run from a terminal has it: a suite started in the
    # background of a shell without job control inherits SIGINT ignored
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt) as caught, _noticed_interrupts():
            try:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(1)  # the handler runs here
            except KeyboardInterrupt:
                raise RuntimeError("database is locked") from None
    finally:
        signal.signal(signal.SIGINT, before)
    assert isinstance(caught.value.__cause__, RuntimeError)
    with pytest.raises(RuntimeError, match="no Ctrl-C"), _noticed_interrupts():
        raise RuntimeError("no Ctrl-C: an error of its own")
