"""The benchmark scripts as a user runs them: ``--help``, bad arguments, their smallest settings.

Behaviour only, never their timings: every script answers ``--help`` and refuses a bad
argument with argparse's one-line error naming it, the cheap ones run at their smallest
settings on small data, say where the data comes from, and print each goal with its
verdict (``met`` or ``MISSED``), whatever the figure measured on this machine.
"""

from __future__ import annotations

import re
import runpy
import subprocess
import sys
from pathlib import Path

import pytest

from collar_gym.data import write_dataset

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = ROOT / "benchmarks"
SCRIPTS = sorted(p.name for p in BENCHMARKS.glob("*.py") if p.name != "arguments.py")
#: How :func:`benchmarks.arguments.goal` prints a goal's line.
GOAL = r"goal: .+ (<|<=|>=) [\d.]+[^;]*; measured [\d.e+-]+[^:]*: (met|MISSED)$"


def run(script: str, *args: str) -> subprocess.CompletedProcess:
    """The script run as ``python benchmarks/SCRIPT ARGS`` (the suite's cache inherited)."""
    return subprocess.run(
        [sys.executable, str(BENCHMARKS / script), *args],
        capture_output=True, text=True, timeout=600, cwd=ROOT,
    )  # fmt: skip


def goals(stdout: str) -> list[str]:
    """The goal lines of a script's output."""
    return [line for line in stdout.splitlines() if line.startswith("goal: ")]


@pytest.fixture
def folder(small_dataset, tmp_path) -> str:
    """The small dataset written as a folder in the public layout."""
    return str(write_dataset(small_dataset, tmp_path / "ds"))


def test_the_goal_line_says_the_verdict_from_the_figure(monkeypatch):
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    from arguments import goal, verdict

    assert verdict(0.9, "<", 1.0) == "met" and verdict(1.0, "<", 1.0) == "MISSED"
    assert verdict(1.0, "<=", 1.0) == "met" and verdict(1.7, ">=", 1.7) == "met"
    assert verdict(float("nan"), ">=", 1.7) == "MISSED"
    line = goal("cached load", 1.25, "<", 1.0, " s")
    assert line == "goal: cached load < 1 s; measured 1.25 s: MISSED"
    assert re.match(GOAL, line)
    assert goal("every policy", 5224.4, "<=", 300, " s").endswith("measured 5224 s: MISSED")


def parse(script: str, args: list[str], monkeypatch) -> SystemExit:
    """The script run in this process as ``python benchmarks/SCRIPT ARGS``, to its exit by
    argparse (its imports are this process's: cheap after the first)."""
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    monkeypatch.setattr(sys, "argv", [script, *args])
    with pytest.raises(SystemExit) as exited:
        runpy.run_path(str(BENCHMARKS / script), run_name="__main__")
    return exited.value


@pytest.mark.parametrize("script", SCRIPTS)
def test_every_script_answers_help(script, monkeypatch, capsys):
    assert parse(script, ["--help"], monkeypatch).code == 0
    assert capsys.readouterr().out.startswith(f"usage: {script} ")


@pytest.mark.parametrize(
    ("script", "args", "named"),
    [
        ("bench_cv.py", ["--data", "{missing}"], "--data"),
        ("bench_env.py", ["--dataset", "{missing}"], "--dataset"),
        ("bench_eval.py", ["--episodes-from", "{missing}"], "--episodes-from"),
        ("bench_latency.py", ["--params", "{not_json}"], "--params"),
        ("bench_load.py", ["--rows", "1"], "--rows"),
        ("bench_memory.py", ["--extra", "-1"], "--extra"),
        ("bench_sim.py", ["--episodes", "0"], "--episodes"),
        ("bench_workers.py", ["--workers", "1"], "--workers"),
        ("separability.py", ["{missing}"], "folder"),
    ],
)
def test_a_bad_argument_gets_one_line_naming_it(script, args, named, tmp_path, monkeypatch, capsys):
    (tmp_path / "params.json").write_text("{not json")
    paths = {"missing": str(tmp_path / "missing"), "not_json": str(tmp_path / "params.json")}
    assert parse(script, [a.format(**paths) for a in args], monkeypatch).code == 2
    out, err = capsys.readouterr()
    last = err.strip().splitlines()[-1]
    assert last.startswith(f"{script}: error: ") and named in last, err
    assert out == ""  # refused before any work


def test_bench_load_uses_a_cache_of_its_own_and_judges_its_goal(_temporary_cache):
    before = sorted(_temporary_cache.rglob("*"))
    done = run("bench_load.py", "--episodes", "3", "--rows", "50")
    assert done.returncode == 0, done.stderr
    (line,) = goals(done.stdout)
    assert line.startswith("goal: cached load, checksums checked < 1 s") and re.match(GOAL, line)
    assert sorted(_temporary_cache.rglob("*")) == before  # nothing written to the user's cache


def test_bench_sim_judges_its_goal():
    done = run("bench_sim.py", "--episodes", "1")
    assert done.returncode == 0, done.stderr
    (line,) = goals(done.stdout)
    assert line.startswith("goal: CPU s of one 60 s episode <= 0.3 s") and re.match(GOAL, line)


def test_separability_names_its_data_and_judges_issue_9(folder):
    done = run("separability.py", folder, "--channels", "fx,mz")
    assert done.returncode == 0, done.stderr
    assert f"data: {folder}" in done.stdout.splitlines()
    (line,) = goals(done.stdout)
    assert line.startswith("goal: the largest folded AUC (issue 9) <= 0.85") and re.match(
        GOAL, line
    )


def test_bench_env_names_its_data_and_judges_the_rates_it_names(folder):
    done = run("bench_env.py", "--dataset", folder, "--steps", "100", "--vec-steps", "80",
               "--rounds", "1", "--skip-memory")  # fmt: skip
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert f"data: {folder}" in lines
    judged = [line for line in lines if "(goal >= 1.5x: " in line]
    # one env and make_vec's default against CartPole's SyncVectorEnv, three streams each
    assert len(judged) == 6
    assert all(re.search(r"\(goal >= 1\.5x: (met|MISSED)\)$", line) for line in judged)
    assert all(
        line.startswith(("single env", "make_vec(8) native vs CartPole sync")) for line in judged
    )


def test_bench_cv_names_its_data(folder):
    done = run("bench_cv.py", "--data", folder, "--folds", "2", "--epochs", "1",
               "--model", "mlp", "--treatment", "original", "--threads", "1")  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(f"data: {folder}: 30 episodes")
    assert "overhead ratio" in done.stdout


def test_bench_latency_judges_every_configuration():
    done = run("bench_latency.py", "--only", "cnn", "--repeats", "1", "--episodes", "1",
               "--seconds", "1.5")  # fmt: skip
    assert done.returncode == 0, done.stderr
    (row,) = [line for line in done.stdout.splitlines() if line.startswith("cnn ")]
    assert row.endswith((" met", " MISSED"))
