"""One run, one folder: a command replaces its own earlier run whole and refuses anything else."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from agents.benchmark import run_benchmark
from agents.common.run_folder import MARKER, check_out, refuse_inside_run, start_run
from collar_gym.data import Dataset, write_dataset
from tests.conftest import make_episode

COMMAND = Path(sys.executable).with_name("collar-screw")


def test_a_new_folder_gets_the_marker_with_the_settings(tmp_path):
    out = start_run(tmp_path / "a" / "run", "demo", {"seed": 3, "data": tmp_path}, progress=print)
    run = json.loads((out / MARKER).read_text())
    assert run["command"] == "demo" and run["settings"] == {"seed": 3, "data": str(tmp_path)}
    assert run["started"].endswith("+00:00") and run["collar_gym"]
    assert [p.name for p in out.iterdir()] == [MARKER]


def test_an_earlier_run_of_the_same_command_is_replaced_whole_and_said(tmp_path):
    out = start_run(tmp_path / "run", "demo", {"seed": 0})
    started = json.loads((out / MARKER).read_text())["started"]
    (out / "pin_level").mkdir()
    (out / "pin_level" / "report.md").write_text("the earlier run's")
    lines: list[str] = []
    start_run(out, "demo", {"seed": 1}, progress=lines.append)
    assert lines == [f"{out}: replacing the demo run started {started}"]
    assert [p.name for p in out.iterdir()] == [MARKER]  # nothing of the earlier run is left
    assert json.loads((out / MARKER).read_text())["settings"] == {"seed": 1}


def test_a_run_folder_from_before_the_marker_is_recognised(tmp_path):
    for name in ("results.json", "report.md", "stale.png"):
        (tmp_path / name).write_text("x")
    lines: list[str] = []
    start_run(tmp_path, "benchmark", {}, progress=lines.append)
    assert lines == [f"{tmp_path}: replacing an earlier run (results.json, report.md)"]
    assert not (tmp_path / "stale.png").exists()


def test_a_folder_that_holds_no_run_is_refused_and_left_alone(tmp_path):
    for name in ("notes.txt", "results.json"):  # half a run's signature is not a run
        (tmp_path / name).write_text("mine")
    with pytest.raises(
        FileExistsError, match=r"is not empty \(notes.txt, results.json\) and holds no 'demo' run"
    ):
        start_run(tmp_path, "demo", {})
    assert (tmp_path / "notes.txt").read_text() == "mine" and not (tmp_path / MARKER).exists()


def test_another_command_s_run_a_file_and_a_broken_marker_are_refused(tmp_path):
    bench = start_run(tmp_path / "bench", "benchmark", {})
    with pytest.raises(FileExistsError, match="holds a 'benchmark' run .* not a 'demo' one"):
        start_run(bench, "demo", {})
    assert (bench / MARKER).exists()
    (tmp_path / "file").write_text("x")
    with pytest.raises(FileExistsError, match="is a file"):
        start_run(tmp_path / "file", "demo", {})
    (bench / MARKER).write_text("{not json")
    with pytest.raises(FileExistsError, match="unreadable run marker"):
        start_run(bench, "benchmark", {})
    # below a file: named, not a NotADirectoryError from mkdir
    with pytest.raises(FileExistsError, match=r"file is a file: .*file/sub/run cannot be made"):
        start_run(tmp_path / "file" / "sub" / "run", "demo", {})


def test_check_out_says_what_would_be_replaced_and_touches_nothing(tmp_path):
    run = start_run(tmp_path / "rl", "agents train-rl", {})
    (run / "model.zip").write_text("weights")
    assert check_out(run, "agents train-rl").startswith("the agents train-rl run started ")
    assert check_out(tmp_path / "new", "agents train-rl") is None
    assert (run / "model.zip").is_file() and not (tmp_path / "new").exists()
    with pytest.raises(FileExistsError, match="holds a 'agents train-rl' run"):
        check_out(run, "demo")
    # the demo's own agent folder is part of the demo's run, not a train-rl run to replace
    demo = start_run(tmp_path / "demo", "demo", {})
    (demo / "rl").mkdir()
    for name in ("rl.json", "model.zip"):
        (demo / "rl" / name).write_text("{}")
    with pytest.raises(FileExistsError, match=r"demo/rl lies inside the run in .*demo"):
        refuse_inside_run(demo / "rl")
    refuse_inside_run(tmp_path / "elsewhere")
    assert (demo / "rl" / "model.zip").is_file()
    result = subprocess.run(
        [str(COMMAND), "agents", "train-rl", "--observation", "window", "--out", str(demo / "rl")],
        capture_output=True, text=True, env={"COLLAR_GYM_CACHE": str(tmp_path / "cache")},
    )  # fmt: skip
    assert result.returncode == 2 and "lies inside the run in" in result.stderr, result.stderr
    assert (demo / "rl" / "model.zip").read_text() == "{}"


def test_the_benchmark_run_twice_into_one_folder_keeps_only_the_second(tmp_path):
    data = Dataset([make_episode(f"e{i}", o, length=300, seed=i)
                    for i, o in enumerate(["mounted", "not_mounted", "jammed"] * 8)])  # fmt: skip
    fresh = Dataset([make_episode(f"f{i}", o, length=300, seed=50 + i)
                     for i, o in enumerate(["mounted", "not_mounted", "jammed"])])  # fmt: skip
    out = tmp_path / "bench"
    run_benchmark(out, data, "tiny", fresh=fresh, progress=lambda _: None)
    (out / "left-over.txt").write_text("from the first run")
    lines: list[str] = []
    run_benchmark(out, data, "tiny", fresh=fresh, progress=lines.append)
    assert lines[0].startswith(f"{out}: replacing the benchmark run started ")
    assert not (out / "left-over.txt").exists()
    assert {"results.json", "report.md", MARKER} <= {p.name for p in out.iterdir()}
    settings = json.loads((out / MARKER).read_text())["settings"]
    assert settings["profile"] == "tiny" and settings["fresh"] == "3 episodes given"
    assert settings["data"] == f"{len(data)} episodes given by the caller"
    assert json.loads((out / "results.json").read_text())["protocol"]["data"] == settings["data"]


def test_the_command_line_names_a_foreign_folder_in_one_line(tmp_path):
    data = write_dataset(Dataset([make_episode(f"e{i}", o, length=300, seed=i)
                                  for i, o in enumerate(["mounted", "jammed"] * 3)]), tmp_path / "ds")  # fmt: skip
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    result = subprocess.run(
        [str(COMMAND), "demo", "--data", str(data), "--out", str(out)],
        capture_output=True, text=True, env={"COLLAR_GYM_CACHE": str(tmp_path / "cache")},
    )  # fmt: skip
    assert result.returncode == 2, result.stderr
    assert f"{out} is not empty (notes.txt) and holds no 'demo' run" in result.stderr
    assert "Traceback" not in result.stderr and [p.name for p in out.iterdir()] == ["notes.txt"]
