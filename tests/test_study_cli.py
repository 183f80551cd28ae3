"""``collar-screw study``'s answers to bad input and interrupts: one line each, no traceback."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import optuna
import pytest
import torch
from typer.testing import CliRunner

from agents.cli import app
from classifiers.storage import shown_url
from classifiers.study import StudyConfig, run_study
from collar_gym.data import write_dataset
from tests.support.learnable import learnable_dataset

torch.set_num_threads(1)
optuna.logging.set_verbosity(optuna.logging.WARNING)

TINY = ["--treatments", "original", "--inputs", "ft", "--trials", "1", "--folds", "2",
        "--epochs", "1", "--segments", "8", "--no-clean"]  # fmt: skip


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return write_dataset(
        learnable_dataset((36, 14, 10)), tmp_path_factory.mktemp("study-cli") / "data"
    )


def _study(data: Path, out: Path, *args: str):
    return CliRunner().invoke(
        app, ["study", "--models", "mlp", *TINY, "--data", str(data), "--out", str(out), *args]
    )


@pytest.mark.parametrize(
    "url, why",
    [
        ("sqlite:////nonexistent/dir/x.db", "the folder /nonexistent/dir does not exist"),
        ("sqlite://x.db", "a SQLite file needs three slashes"),
        ("sqlite:///", "no file: the studies would live in memory"),
        ("postgresql://postgres:S3cretPW@127.0.0.1:1/x", "Connection refused"),
        ("postgres://postgres@127.0.0.1/x", "unknown database kind"),
        ("mysql://u:S3cretPW@127.0.0.1/db", "Failed to import DB access module"),
        ("http://x", "unknown database kind"),
        ("optuna.db", "neither a URL nor journal:PATH"),
    ],
)
def test_a_bad_storage_is_one_line_before_the_data_loads(data, tmp_path, url, why):
    result = _study(data, tmp_path / "out", "--storage", url)
    assert result.exit_code == 2, result.output
    assert f"error: --storage {shown_url(url)}: " in result.output and why in result.output
    assert (
        "expected sqlite:///PATH, postgresql://" in result.output
        and "or journal:PATH" in result.output
    )
    assert "Traceback" not in result.output and "S3cretPW" not in result.output
    assert "study (quick)" not in result.output  # refused before the data loaded


def test_a_password_is_masked_wherever_the_storage_is_shown():
    assert (
        shown_url("postgresql://postgres:S3cretPW@db:5432/x")
        == "postgresql://postgres:***@db:5432/x"
    )
    assert shown_url("mysql+pymysql://u:p@ss@h/db") == "mysql+pymysql://u:***@h/db"
    assert (
        shown_url("postgresql://u@h/db?sslmode=require&password=S3cret&x=1")
        == "postgresql://u@h/db?sslmode=require&password=***&x=1"
    )
    for url in ("postgresql://postgres@db/x", "sqlite:///a:b@c.db", "journal:/tmp/a:b@c"):
        assert shown_url(url) == url


def test_the_report_masks_the_databases_password(postgres, tmp_path):
    url = postgres.database().replace("postgres@", "postgres:S3cretPW@")  # trust: it is ignored
    config = StudyConfig(
        models=("mlp",), treatments=("original",), inputs=("ft",), trials=1, folds=2, epochs=1,
        preprocessing={"segments": 8, "clean": False},
    )  # fmt: skip
    lines: list[str] = []
    run_study(learnable_dataset((36, 14, 10)), config, tmp_path, url, progress=lines.append)
    report = (tmp_path / "report.md").read_text()
    assert f"- storage: {url.replace(':S3cretPW@', ':***@')}" in report
    written = [report, (tmp_path / "results.json").read_text(), *lines]
    assert not any("S3cretPW" in text for text in written)


def test_a_repeated_name_is_refused_in_one_line(data, tmp_path):
    result = _study(data, tmp_path / "out", "--inputs", "ft,ft")
    assert result.exit_code == 2 and "error: inputs ['ft'] given more than once" in result.output
    assert "Traceback" not in result.output and not (tmp_path / "out").exists()


def test_a_budget_nothing_fits_ends_in_one_line(data, tmp_path):
    out = tmp_path / "out"
    result = _study(data, out, "--max-params", "10", "--storage", f"journal:{tmp_path / 'j.log'}")
    assert result.exit_code == 2, result.output
    assert "error: no configuration of mlp fits within --max-params 10: 50 draws" in result.output
    assert "waiting for trials" not in result.output and "Traceback" not in result.output


def test_ctrl_c_ends_the_command_in_one_line_and_a_rerun_resumes(data, tmp_path):
    out = tmp_path / "out"
    command = [sys.executable, "-m", "agents.cli", "study", "--models", "mlp", *TINY,
               "--trials", "50", "--data", str(data), "--out", str(out)]  # fmt: skip
    proc = subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
        # as from a terminal: a background job's ignored SIGINT would be inherited
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    lines = []
    for line in proc.stdout:  # interrupt inside the search, once a trial is done
        lines.append(line)
        if "] trial 0 " in line:
            break
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    rest, _ = proc.communicate(timeout=60)
    output = "".join(lines) + rest
    assert proc.returncode == 130, output
    assert "interrupted: the finished trials are kept in sqlite:///" in output
    assert "rerun the same command to resume" in output
    assert "Traceback" not in output and "KeyboardInterrupt" not in output


def test_an_out_that_cannot_be_a_folder_is_named_before_the_data_loads(data, tmp_path):
    (tmp_path / "afile").write_text("mine")
    for out, message in ((tmp_path / "afile", "is a file: expected a folder for the study"),
                         (tmp_path / "afile" / "sub", "afile is a file, so the folder cannot")):  # fmt: skip
        result = _study(data, out)
        assert result.exit_code != 0 and message in str(result.exception), result.output
    assert (tmp_path / "afile").read_text() == "mine"


def test_an_out_of_other_files_is_refused_and_a_study_s_own_folder_resumed(data, tmp_path):
    # the study wrote its report.md and results.json over those of a demo run, or of a user
    demo = tmp_path / "demo"
    demo.mkdir()
    for name in ("collar-screw-run.json", "report.md", "results.json"):
        (demo / name).write_text("the demo's")
    result = _study(data, demo)
    assert isinstance(result.exception, FileExistsError), result.output
    message = " ".join(str(result.exception).split())
    assert "(collar-screw-run.json, report.md, results.json) and holds no study" in message
    assert all((demo / n).read_text() == "the demo's" for n in ("report.md", "results.json"))
    # a study's own folder is resumed: its default storage, or the --storage file kept in it
    journal = tmp_path / "journaled"
    journal.mkdir()  # a journal's folder must exist
    for out, args in ((tmp_path / "study", ()), (journal, ("--storage", f"journal:{journal / 'j.log'}"))):  # fmt: skip
        assert _study(data, out, *args, "--search-only").exit_code == 0
        assert _study(data, out, *args).exit_code == 0, out
        assert (out / "report.md").is_file()
