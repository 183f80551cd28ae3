"""``collar-screw data describe|validate`` as a user runs them."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from agents.cli import app
from collar_gym.data import write_dataset
from tests.conftest import make_episode
from tests.support.folders import EXPECTED, broken_folder

COMMAND = Path(sys.executable).with_name("collar-screw")


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("COLLAR_GYM_CACHE", str(tmp_path / "cache"))


def test_validate_names_every_problem(tmp_path):
    root = broken_folder(tmp_path / "ds")
    result = CliRunner().invoke(app, ["data", "validate", str(root)])
    assert result.exit_code == 1
    for file, row, column, reason in EXPECTED:
        where = ", ".join(
            [file] + ([f"line {row}"] if row else []) + ([f"column {column!r}"] if column else [])
        )
        assert f"error {where}: " in result.output and reason in result.output
    assert (
        "warning data: 1 file(s) in data/ not listed in meta.csv, not loaded: stray.csv"
        in result.output
    )
    assert f"{len(EXPECTED)} error(s), 1 warning(s)" in result.output


def test_validate_clean_with_warning_exits_zero(tmp_path):
    root = write_dataset([make_episode("a", "mounted", 40)], tmp_path / "ds")
    (root / "data" / "extra.csv").write_text("time\n")
    result = CliRunner().invoke(app, ["data", "validate", str(root)])
    assert result.exit_code == 0, result.output
    assert "extra.csv" in result.output and "valid" in result.output


def test_describe(tmp_path):
    episodes = [make_episode(f"m{i}", "mounted", 40 + 10 * i, seed=i) for i in range(3)]
    episodes += [make_episode("j0", "jammed", 60, source="sim")]
    root = write_dataset(episodes, tmp_path / "ds")
    result = CliRunner().invoke(app, ["data", "describe", str(root)])
    assert result.exit_code == 0, result.output
    out = result.output
    for expected in ("4 episodes", "mounted", "75.0%", "jammed", "25.0%", "40 / 55 / 60", "12.000", "18: x, y, z",
                     "real 3, sim 1"):  # fmt: skip
        assert expected in out, expected


def test_describe_fails_when_every_episode_is_skipped_and_plot_writes_its_name(tmp_path):
    episodes = [make_episode(f"m{i}", o, 60, seed=i) for i, o in enumerate(["mounted", "jammed"])]
    root = write_dataset(episodes, tmp_path / "ds")
    runner = CliRunner()
    # plot: the PNG goes to the name given, suffix or not (it went to "noext.png" before)
    result = runner.invoke(app, ["data", "plot", str(root), "--out", str(tmp_path / "noext"),
                                 "--per-class", "1"])  # fmt: skip
    assert result.exit_code == 0 and f"wrote {tmp_path / 'noext'}" in result.output, result.output
    assert (tmp_path / "noext").read_bytes()[:4] == b"\x89PNG" and not (
        tmp_path / "noext.png"
    ).exists()
    result = runner.invoke(app, ["data", "plot", str(root), "--out", str(tmp_path)])
    assert result.exit_code != 0 and "is a folder: expected the PNG file" in str(result.exception)
    for name in ("m0", "m1"):
        (root / "data" / f"{name}.csv").write_text("")
    result = runner.invoke(app, ["data", "describe", str(root)])
    assert result.exit_code == 1 and "skipped 2 bad episode(s)" in result.output, result.output


def test_bad_data_never_shows_a_traceback(tmp_path):
    """Through the installed console script, as a new user would."""
    root = broken_folder(tmp_path / "ds")
    validate = subprocess.run([COMMAND, "data", "validate", root], capture_output=True, text=True)
    assert validate.returncode == 1 and "Traceback" not in validate.stdout + validate.stderr
    assert "unknown label 'exploded'" in validate.stdout
    (root / "meta.csv").write_text("sample;label\n")
    describe = subprocess.run([COMMAND, "data", "describe", root], capture_output=True, text=True)
    assert describe.returncode == 2 and "Traceback" not in describe.stdout + describe.stderr
    assert "meta.csv, line 1: fields are separated by semicolons" in " ".join(
        describe.stderr.split()
    )


def test_simulate_refuses_a_file_as_its_folder(tmp_path):
    (tmp_path / "afile").write_text("mine")
    command = [COMMAND, "simulate", "--out", tmp_path / "afile", "--episodes", "1"]
    result = subprocess.run(command, capture_output=True, text=True)
    assert result.returncode == 2 and "Traceback" not in result.stdout + result.stderr
    assert "afile exists and is not a folder" in " ".join(result.stderr.split())
    assert (tmp_path / "afile").read_text() == "mine"


def test_simulate_refuses_before_simulating(tmp_path):
    # a folder that holds no dataset was refused with --overwrite only after the simulation;
    # bad simulator settings are named (a negative --seed: tests/test_cli_commands.py)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "keep.txt").write_text("mine")
    runner = CliRunner()
    for args, message in (
        (["--out", str(mine), "--overwrite"], "is not a dataset folder (no meta.csv)"),
        (["--out", str(mine)], "exists and is not empty: pass --overwrite"),
        (["--out", str(tmp_path / "new"), "--alignment", "inf"], "alignment_duration=inf"),
        (["--out", str(tmp_path / "new"), "--alignment", "1e12"], "expected at most 3600 s"),
    ):
        result = runner.invoke(app, ["simulate", "--episodes", "400", *args])
        assert result.exit_code != 0 and message in " ".join(str(result.exception).split()), args
    assert [p.name for p in mine.iterdir()] == ["keep.txt"] and not (tmp_path / "new").exists()


def test_the_plot_marks_only_what_an_episode_holds():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from collar_gym.cli.plot import _draw

    recorded = make_episode("r", "mounted", 40)
    recorded.phases, recorded.events = None, {}
    simulated = make_episode("s", "jammed", 40)
    simulated.events = {"first_contact": 0.1, "jam_onset": 0.3}
    fig, (a, b) = plt.subplots(1, 2)
    assert _draw(a, recorded) == set()  # real data: no phases or events to put in the legend
    assert _draw(b, simulated) >= {"first_contact", "jam_onset"}
    plt.close(fig)


def test_the_data_commands_take_the_folder_as_the_others_do(tmp_path, monkeypatch):
    root = write_dataset([make_episode("a", "mounted", 40)], tmp_path / "ds")
    for args in (["--data", str(root)], []):
        if not args:  # no folder: $COLLAR_GYM_DATA, as for every command's --data
            monkeypatch.setenv("COLLAR_GYM_DATA", str(root))
        result = CliRunner().invoke(app, ["data", "describe", *args])
        assert result.exit_code == 0 and "mounted     │        1" in result.output, result.output
        result = CliRunner().invoke(app, ["data", "validate", *args])
        assert result.exit_code == 0 and f"{root}: valid" in result.output, result.output
        out = tmp_path / f"plot{len(args)}.png"
        result = CliRunner().invoke(app, ["data", "plot", *args, "--out", str(out)])
        assert result.exit_code == 0 and out.exists(), result.output
    other = tmp_path / "other"
    result = CliRunner().invoke(app, ["data", "describe", str(root), "--data", str(other)])
    words = " ".join(w for w in result.output.split() if w != "│")  # rich's box, wrapped
    assert result.exit_code == 2 and "give the folder once" in words, words


def test_simulate_refuses_a_folder_below_a_file_before_simulating(tmp_path, monkeypatch):
    # it simulated first, then ended in NotADirectoryError's traceback
    import collar_gym.simulation

    def no_simulation(*_args, **_kwargs):
        raise AssertionError("simulated before --out was checked")

    monkeypatch.setattr(collar_gym.simulation, "simulate_dataset", no_simulation)
    (tmp_path / "afile").write_text("mine")
    result = CliRunner().invoke(app, ["simulate", "--out", str(tmp_path / "afile" / "sub")])
    assert isinstance(result.exception, FileExistsError), result.output
    assert "afile is a file, so the folder cannot be made" in str(result.exception)
    assert (tmp_path / "afile").read_text() == "mine"


def test_simulate_and_plot_say_what_they_replace(tmp_path):
    runner = CliRunner()
    out = tmp_path / "sim"
    args = ["simulate", "--episodes", "1", "--workers", "1", "--alignment", "0.5",
            "--out", str(out)]  # fmt: skip
    first = runner.invoke(app, args)
    assert first.exit_code == 0 and "replacing" not in first.output, first.output
    again = runner.invoke(app, [*args, "--overwrite"])
    assert again.exit_code == 0, again.output
    assert f"{out}: replacing the dataset there (--overwrite)" in " ".join(again.output.split())
    png = tmp_path / "episodes.png"
    for replaced in (False, True):
        result = runner.invoke(app, ["data", "plot", str(out), "--out", str(png)])
        assert result.exit_code == 0, result.output
        assert ("(replacing the file there)" in result.output) == replaced, result.output
    (tmp_path / "afile").write_text("mine")
    below = runner.invoke(
        app, ["data", "plot", str(out), "--out", str(tmp_path / "afile" / "x.png")]
    )
    assert isinstance(below.exception, FileExistsError) and "afile is a file" in str(
        below.exception
    )
