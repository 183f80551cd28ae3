"""What every ``collar-screw`` command tells a new user: each option's default, a bad path or
seed in one line, and a folder it would write over refused before the data loads."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from agents.cli import app

COMMAND = Path(sys.executable).with_name("collar-screw")


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("COLLAR_GYM_CACHE", str(tmp_path / "cache"))


def _commands(group, prefix: tuple[str, ...] = ()):
    """Every command of the tree below ``group``, by its full name (``agents evaluate``)."""
    for name, command in group.commands.items():
        if hasattr(command, "commands"):  # a group
            yield from _commands(command, (*prefix, name))
        else:
            yield " ".join((*prefix, name)), command


def _option(command: str, name: str):
    commands = dict(_commands(typer.main.get_command(app)))
    return next(p for p in commands[command].params if name in p.opts)


def test_every_option_left_out_says_what_it_gives():
    # an optional value whose default is None shows none: its help must say what leaving it out
    # does (the study's --trials, --folds, --objective... said nothing)
    silent = [
        f"{command} {param.opts[0]}"
        for command, cli in _commands(typer.main.get_command(app))
        for param in cli.params
        if param.param_type_name == "option"
        and not (param.is_flag or param.required)
        and param.default is None
        and "default" not in (param.help or "").lower()
    ]
    assert not silent, silent


def test_the_study_help_gives_the_profiles_own_defaults():
    from classifiers.estimator import TimeSeriesClassifier
    from classifiers.study import PROFILES

    quick, paper = PROFILES["quick"], PROFILES["paper"]
    for option, shown in (
        ("--trials", f"quick {quick.trials}, paper {paper.trials}"),
        ("--folds", f"quick {quick.folds}, paper {paper.folds}"),
        ("--epochs", f"quick {quick.epochs}, paper the estimator's 100"),
        ("--max-params", f"quick {quick.max_params}, paper none"),
        ("--treatments", f"quick {','.join(quick.treatments)}; paper all four"),
        ("--inputs", f"quick {','.join(quick.inputs)}; paper {','.join(paper.inputs)}"),
        ("--objective", f"Default: {paper.objective}"),
        ("--seed", f"Default: {paper.seed}"),
    ):
        assert shown in _option("study", option).help, option
    assert paper.epochs is None and TimeSeriesClassifier("cnn").epochs == 100
    assert len(paper.treatments) == 4 and paper.max_params is None
    assert len(quick.models) == len(paper.models) == 5
    assert (quick.objective, quick.seed) == (paper.objective, paper.seed)


def test_the_demo_help_gives_its_candidates_epochs():
    from agents.demo import DEMO_CANDIDATES

    epochs = " and ".join(str(c["epochs"]) for c in DEMO_CANDIDATES.values())
    assert f"own ({epochs})" in _option("demo", "--epochs").help


def test_a_file_given_as_the_classifier_folder_is_one_line(tmp_path):
    """Through the installed console script, as a new user would (a traceback before)."""
    (tmp_path / "afile").write_text("mine")
    for command in (["agents", "evaluate"], ["agents", "train-rl"]):
        args = [*command, "--classifier", tmp_path / "afile", "--out", tmp_path / "out"]
        result = subprocess.run([COMMAND, *args], capture_output=True, text=True)
        output = " ".join((result.stdout + result.stderr).split())
        assert result.returncode == 2 and "Traceback" not in output, output
        assert "afile is a file: expected a classifier artifact folder" in output
    assert (tmp_path / "afile").read_text() == "mine" and not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "command, run",
    [(["demo"], "demo"), (["benchmark", "--profile", "tiny"], "benchmark"),
     (["agents", "evaluate", "--classifier", "CLASSIFIER"], "agents evaluate")],
)  # fmt: skip
def test_a_folder_of_other_files_is_refused_before_the_data_loads(
    command, run, tmp_path, monkeypatch
):
    # the demo and the benchmark loaded (on a fresh machine: simulated) the data first
    import collar_gym.sources

    def no_load(*_args, **_kwargs):
        raise AssertionError("the data was loaded before --out was checked")

    monkeypatch.setattr(collar_gym.sources, "resolve_dataset", no_load)
    if "CLASSIFIER" in command:
        from tests.support.artifacts import small_artifact

        artifact, _ = small_artifact(epochs=1)
        artifact.save(tmp_path / "clf")
        command = [str(tmp_path / "clf") if a == "CLASSIFIER" else a for a in command]
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("mine")
    result = CliRunner().invoke(app, [*command, "--out", str(mine)])
    assert isinstance(result.exception, FileExistsError), result.output
    assert f"holds no '{run}' run" in str(result.exception)
    assert [p.name for p in mine.iterdir()] == ["notes.txt"]


def test_train_rl_names_only_the_folders_it_wrote(tmp_path):
    # it said "checkpoints in OUT/checkpoints" with --checkpoint-freq 0, which writes none
    from collar_gym.data import write_dataset
    from tests.support.learnable import learnable_dataset

    data = write_dataset(learnable_dataset((36, 14, 10)), tmp_path / "data")
    runner = CliRunner()
    for freq, checkpoints in (("0", False), ("32", True)):
        out = tmp_path / f"rl{freq}"
        args = ["agents", "train-rl", "--observation", "window", "--timesteps", "64",
                "--n-envs", "1", "--checkpoint-freq", freq, "--data", str(data), "--out", str(out)]  # fmt: skip
        result = runner.invoke(app, args)
        said = " ".join(result.output.split())
        assert result.exit_code == 0, result.output
        assert f"saved {out / 'model.zip'}; TensorBoard logs in {out / 'tensorboard'}" in said
        assert (f"checkpoints in {out / 'checkpoints'}" in said) == checkpoints, said
        assert (out / "checkpoints").is_dir() == checkpoints


def test_a_negative_seed_is_refused_as_given(tmp_path):
    # the demo started its run (replacing an earlier one) and failed in scikit-learn's
    # train_test_split; the study and the plot said numpy's "expected non-negative integer"
    from collar_gym.data import write_dataset
    from tests.support.learnable import learnable_dataset

    data = str(write_dataset(learnable_dataset((36, 14, 10)), tmp_path / "data"))
    out = tmp_path / "out"
    for command in (["simulate"], ["study"], ["demo", "--data", data], ["data", "plot", data],
                    ["agents", "train-rl", "--observation", "window", "--data", data]):  # fmt: skip
        result = CliRunner().invoke(app, [*command, "--seed", "-1", "--out", str(out)])
        said = " ".join(w for w in result.output.split() if w != "│")  # rich's box, wrapped
        assert result.exit_code == 2, command
        assert "Invalid value for '--seed': Input should be greater than or equal to 0" in said
        assert not out.exists(), command
        # nor one NumPy's 32-bit seeding refuses (SB3 seeds it with the run's seed)
        result = CliRunner().invoke(app, [*command, "--seed", str(2**32), "--out", str(out)])
        said = " ".join(w for w in result.output.split() if w != "│")
        assert result.exit_code == 2, command
        assert (
            "Invalid value for '--seed': Input should be less than or equal to 4294967295" in said
        )
        assert not out.exists(), command
