"""A small study end to end: the report, the figures and results.json."""

from __future__ import annotations

import json
from dataclasses import replace

import matplotlib.pyplot as plt
import numpy as np
import optuna
import pytest
import torch

from classifiers.study import PROFILES, StudyConfig, _jsonable, profile_config, run_study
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
    # its confusion matrix stays beside this report's figures: said too
    assert (tmp_path / "confusion" / "cnn-original-ft.png").exists()
    assert any("confusion: cnn-original-ft.png)" in line for line in lines)
    assert (
        "- confusion/ of earlier runs: cnn-original-ft.png" in (tmp_path / "report.md").read_text()
    )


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


def _scored(cm: list[list[int]]) -> dict:
    """task_metrics of the verdicts a confusion matrix (rows true class) counts."""
    from classifiers.metrics import task_metrics

    pairs = [(i, j) for i, row in enumerate(cm) for j, n in enumerate(row) for _ in range(n)]
    y_true, y_pred = (np.array(v) for v in zip(*pairs, strict=True))
    return _jsonable(task_metrics(y_true, y_pred))


def _run(model, treatment, inputs, folds: list[list[list[int]]], test: list[list[int]]) -> dict:
    """A run of results.json scored on the folds' and the test part's confusion matrices."""
    scored = [_scored(cm) for cm in folds]
    cv = {k: [s[k] for s in scored] for k in scored[0]}
    return {"model": model, "treatment": treatment, "inputs": inputs, "params": {},
            "n_params": 1000, "cv": cv, "test": _scored(test)}  # fmt: skip


#: A fold of 16 episodes (10 mounted, 3 not mounted, 3 jammed): jams caught 0 to 3 times.
def _fold(caught: int) -> list[list[int]]:
    return [[8, 2, 0], [1, 2, 0], [3 - caught, 0, caught]]


def test_the_balancing_finding_tells_a_raise_within_the_folds_noise_and_names_the_inputs():
    from classifiers.report_findings import balancing_effect

    runs = []
    for inputs in ("ft", "ft+rot"):
        runs += [
            _run("mlp", "original", inputs, [_fold(1), _fold(0), _fold(2)], _fold(1)),
            _run("mlp", "balanced", inputs, [_fold(3), _fold(0), _fold(1)], _fold(1)),
        ]
    runs.append(_run("cnn", "original", "ft", [_fold(0)] * 3, _fold(0)))
    runs.append(_run("cnn", "balanced", "ft", [_fold(3)] * 3, _fold(3)))
    line = balancing_effect(runs)
    # +1/9 in the mean, but the folds disagree (corrected p 0.83); the CNN's +1 in every fold
    assert "3 of 3 model/input pairs" in line and "MLP / ft +0.11, corrected p 0.8333" in line
    assert "MLP / ft+rot +0.11" in line and "CNN / ft +1.00, the same in every fold" in line
    assert "1 of them beyond the folds' noise" in line


def test_a_run_collapsing_on_the_test_part_only_says_so():
    from classifiers.report_findings import collapsed

    run = _run("mlp", "original", "ft", [_fold(1)] * 3, [[7, 0, 0], [3, 0, 0], [2, 0, 0]])
    assert collapsed([run]) == (
        "- mlp-original-ft: predicts a single class (mounted) on the test part "
        "(in none of the 3 folds)"
    )
    assert collapsed([_run("mlp", "original", "ft", [_fold(1)] * 3, _fold(1))]) == (
        "No run predicts a single class in any fold or on the test part."
    )


def test_the_bar_plot_labels_each_bar_and_tells_a_zero_from_a_run_not_in_the_study():
    from classifiers.report_figures import NOT_RUN, mounted_precision_figure

    no_mounted_verdict = [[0, 2, 8], [0, 3, 0], [0, 0, 3]]  # precision 0/0, counted as 0
    runs = [
        _run("mlp", "original", "ft", [_fold(1)] * 3, _fold(1)),
        _run("mlp", "balanced", "ft", [no_mounted_verdict, _fold(1), _fold(1)], _fold(1)),
        _run("cnn", "original", "ft", [_fold(1)] * 3, _fold(1)),
    ]
    fig = mounted_precision_figure(runs)
    (ax,) = fig.axes
    # MLP original, CNN original, MLP balanced (8/11 in two folds, 0 in one), CNN balanced
    assert [t.get_text() for t in ax.texts] == ["0.73", "0.73", "0.48 †1/3", NOT_RUN]
    assert ax.get_xlim() == (-0.5, 1.5)  # the missing bar's place stays in the panel
    assert any(t.get_text().startswith("†k/n: undefined") for t in fig.texts)  # the mark said
    assert ax.get_legend().get_bbox_to_anchor().x0 > ax.bbox.x1 - 1  # beside the panel
    plt.close(fig)


def test_the_difficulty_check_names_the_threshold_the_baseline_stays_below():
    from classifiers.report_findings import difficulty, too_easy

    # every mounted verdict right (precision 1), one jam of 3 caught in every fold
    sure = [[10, 0, 0], [0, 3, 0], [0, 2, 1]]
    line = difficulty([_run("cnn", "original", "ft", [sure] * 3, sure)])
    assert line.endswith("not too easy: the baseline stays below the jammed recall threshold.")
    line = difficulty([_run("cnn", "original", "ft", [_fold(1)] * 3, _fold(1))])
    assert line.endswith("below the mounted precision and the jammed recall thresholds.")
    perfect = [[10, 0, 0], [0, 3, 0], [0, 0, 3]]
    assert too_easy([_run("cnn", "original", "ft", [perfect] * 3, perfect)])


def test_the_t_tests_of_a_task_cost_study_compare_its_cost_too(tmp_path):
    from classifiers.report import write_report

    runs = [
        _run("mlp", "original", "ft", [_fold(1), _fold(0), _fold(2)], _fold(1)),
        _run("cnn", "original", "ft", [_fold(3), _fold(2), _fold(2)], _fold(2)),
    ]
    report = write_report(runs, tmp_path, {"objective": "task_cost"}).read_text()
    tests = report.split("## Paired t-tests between the top 2 runs by task_cost")[1]
    assert [line.split(" | ")[2] for line in tests.splitlines() if line.startswith("| cnn")] == [
        "mounted_precision",
        "jammed_recall",
        "expected_cost",
    ]
    # the cheaper CNN first, as the objective ranks them; the same bytes when written again
    assert "| cnn-original-ft | mlp-original-ft |" in tests
    first = {p.name: p.read_bytes() for p in sorted(tmp_path.rglob("*")) if p.is_file()}
    write_report(runs, tmp_path, {"objective": "task_cost"})
    assert first == {p.name: p.read_bytes() for p in sorted(tmp_path.rglob("*")) if p.is_file()}


def test_table2_of_another_part_is_refused():
    from classifiers.report_tables import table2

    with pytest.raises(ValueError, match="part 'folds': expected 'cv' or 'test'"):
        table2([_run("mlp", "original", "ft", [_fold(1)] * 3, _fold(1))], "folds")
