"""A small study end to end: the report, the figures and results.json."""

from __future__ import annotations

import json
from dataclasses import replace

import optuna
import pytest
import torch

from classifiers.study import PROFILES, StudyConfig, profile_config, run_study
from tests.support.learnable import learnable_dataset

torch.set_num_threads(1)
optuna.logging.set_verbosity(optuna.logging.WARNING)

RUN_KEYS = {"model", "treatment", "inputs", "params", "n_params", "cv", "test"}


def _check_outputs(out, runs, folds):
    results = json.loads((out / "results.json").read_text())
    assert list(results) == ["runs"] and len(results["runs"]) == runs
    for run in results["runs"]:
        assert set(run) == RUN_KEYS
        assert isinstance(run["n_params"], int) and run["n_params"] > 0
        assert all(len(v) == folds for v in run["cv"].values())
        assert 0.0 <= run["test"]["mounted_precision"] <= 1.0
        assert len(run["test"]["confusion"]) == 3
        assert (
            out / "confusion" / f"{run['model']}-{run['treatment']}-{run['inputs']}.png"
        ).stat().st_size > 0
        assert (
            out / "models" / f"{run['model']}-{run['treatment']}-{run['inputs']}" / "artifact.json"
        ).exists()
    assert (out / "mounted_precision.png").read_bytes()[:4] == b"\x89PNG"
    return results, (out / "report.md").read_text()


def test_small_study_writes_report_figures_and_results(tmp_path):
    config = StudyConfig(
        models=("cnn",), treatments=("balanced",), inputs=("ft",), trials=2, folds=2, epochs=2,
        preprocessing={"segments": 10, "clean": False},
    )  # fmt: skip
    lines: list[str] = []
    run_study(learnable_dataset((36, 14, 10)), config, tmp_path, progress=lines.append)
    _, report = _check_outputs(tmp_path, 1, 2)
    assert "Table 2 analogue" in report and "Table 3 analogue" in report and "Difficulty" in report
    assert "| CNN |" in report
    assert (
        "| cnn-balanced-ft |" in report.split("Beside")[1]
        and "| 0.90 |" in report.split("Beside")[1]
    )  # paper's Pr
    assert (
        sum("] trial " in line for line in lines) == 2 and "retrained on 48 episodes" in lines[-2]
    )
    assert (tmp_path / "optuna.db").exists()


def test_two_runs_get_paired_tests(tmp_path):
    config = StudyConfig(
        models=("mlp", "cnn"), treatments=("original",), inputs=("ft",), trials=1, folds=3, epochs=1,
        preprocessing={"segments": 8, "clean": False},
    )  # fmt: skip
    run_study(
        learnable_dataset((36, 14, 10)),
        config,
        tmp_path,
        storage=f"journal:{tmp_path / 'j.log'}",
        progress=None,
    )
    _, report = _check_outputs(tmp_path, 2, 3)
    tests = report.split("Paired t-tests")[1]
    assert "mlp-original-ft" in tests and "cnn-original-ft" in tests and "p (corrected)" in tests
    assert not (tmp_path / "optuna.db").exists()
    # again with one run of the two: the other's models stay, and that is said
    lines: list[str] = []
    run_study(
        learnable_dataset((36, 14, 10)),
        replace(config, models=("mlp",)),
        tmp_path,
        storage=f"journal:{tmp_path / 'j.log'}",
        progress=lines.append,
    )
    assert (tmp_path / "models" / "cnn-original-ft" / "artifact.json").exists()
    assert any("also holds cnn-original-ft, from an earlier run" in line for line in lines)
    assert "models of earlier runs, not in this report" in (tmp_path / "report.md").read_text()


def test_a_study_of_other_data_is_refused_before_its_trials_are_counted(tmp_path):
    config = StudyConfig(
        models=("mlp",), treatments=("original",), inputs=("ft",), trials=1, folds=2, epochs=1,
        preprocessing={"segments": 8, "clean": False},
    )  # fmt: skip
    run_study(learnable_dataset((36, 14, 10)), config, tmp_path, progress=None)
    lines: list[str] = []
    with pytest.raises(ValueError, match="run with other settings .*data: stored"):
        run_study(learnable_dataset((36, 14, 10), seed=1), config, tmp_path, progress=lines.append)
    assert not any(line.startswith("progress:") for line in lines), lines


def test_profiles():
    quick = PROFILES["quick"]
    assert len(quick.grid) == 10 and quick.trials == 3 and quick.folds == 3
    paper = PROFILES["paper"]
    assert (
        len(paper.grid) == 40 and paper.trials == 100 and paper.folds == 10 and paper.epochs is None
    )
    assert profile_config("paper", trials=5, models=None).trials == 5
    with pytest.raises(ValueError, match="unknown profile"):
        profile_config("huge")
    with pytest.raises(ValueError, match="unknown model"):
        profile_config("quick", models=("svm",))


def test_study_command_on_a_dataset_folder(tmp_path):
    from typer.testing import CliRunner

    from agents.cli import app
    from collar_gym.data import write_dataset

    data = write_dataset(learnable_dataset((36, 14, 10), seed=1), tmp_path / "data")
    out = tmp_path / "out"
    args = [
        "study",
        "--profile",
        "quick",
        "--models",
        "lstm",
        "--treatments",
        "original",
        "--trials",
        "1",
    ]
    args += [
        "--folds",
        "2",
        "--epochs",
        "1",
        "--segments",
        "8",
        "--data",
        str(data),
        "--out",
        str(out),
    ]
    result = CliRunner().invoke(app, args, catch_exceptions=False)
    assert result.exit_code == 0, result.output
    assert "1 runs x 1 trials x 2 folds on 60 episodes" in result.output
    results, report = _check_outputs(out, 1, 2)
    assert "- data: " + str(data) in report and "'segments': 8" in report
    # the same command again: the study holds its trial, nothing is retrained in the search
    again = CliRunner().invoke(app, args, catch_exceptions=False)
    assert "nothing to run" in again.output
    assert (
        json.loads((out / "results.json").read_text())["runs"][0]["cv"] == results["runs"][0]["cv"]
    )


def test_a_report_of_studies_run_with_other_settings_or_data_is_refused(tmp_path):
    config = StudyConfig(
        models=("mlp",), treatments=("original",), inputs=("ft",), trials=1, folds=2, epochs=1,
        preprocessing={"segments": 8, "clean": False},
    )  # fmt: skip
    dataset = learnable_dataset((36, 14, 10))
    run_study(dataset, config, tmp_path, progress=None, report=False)
    other = replace(config, epochs=2, seed=7)
    with pytest.raises(ValueError, match="epochs: stored 1, asked 2, seed: stored 0, asked 7"):
        run_study(dataset, other, tmp_path, progress=None, search=False)
    with pytest.raises(ValueError, match="run with other settings .*data: stored"):
        run_study(learnable_dataset((36, 14, 10), seed=1), config, tmp_path, None, search=False)
    assert not (tmp_path / "results.json").exists() and not (tmp_path / "models").exists()


def test_a_grid_naming_a_run_twice_is_refused():
    with pytest.raises(ValueError, match=r"model \['mlp'\] given more than once"):
        StudyConfig(models=("mlp", "cnn", "mlp"))
    with pytest.raises(ValueError, match=r"inputs \['ft'\] given more than once"):
        StudyConfig(inputs=("ft", "ft"))
