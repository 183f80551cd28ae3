"""validate_dataset: every problem of every episode, with its file, line and column."""

from __future__ import annotations

import pytest

from collar_gym.data import validate_dataset, write_dataset
from tests.conftest import make_episode
from tests.support.folders import EXPECTED, HEADER, broken_folder, make_folder, rows_text


def test_every_problem_is_reported(tmp_path):
    problems = validate_dataset(broken_folder(tmp_path))
    errors = [p for p in problems if p.severity == "error"]
    assert len(errors) == len(EXPECTED)
    for p, (file, row, column, reason) in zip(errors, EXPECTED, strict=True):
        assert (p.file, p.row, p.column) == (file, row, column)
        assert reason in p.reason
    (warning,) = [p for p in problems if p.severity == "warning"]
    assert warning.file == "data" and "stray.csv" in warning.reason


def test_all_problems_of_one_file(tmp_path):
    lines = (HEADER + "\n" + rows_text()).splitlines()
    lines[2] = lines[2].replace(",1.1,", ",abc,").replace(",2.3,", ",inf,")
    lines[4] = "0.0" + lines[4][lines[4].index(",") :]
    make_folder(tmp_path, "id,outcome\na,mounted\n", {"a.csv": "\n".join(lines) + "\n"})
    found = [(p.row, p.column, p.reason.split(":")[0]) for p in validate_dataset(tmp_path)]
    assert found == [
        (3, "x", "'abc' is not a number"),
        (3, "vx", "infinity is not allowed"),
        (5, "time", "time 0.0 does not increase from 0.024 on line 4"),
    ]


def test_without_meta_every_data_file_is_still_checked(tmp_path):
    make_folder(tmp_path, "", {"a.csv": HEADER + "\n", "b.csv": HEADER + "\n" + rows_text()})
    (tmp_path / "meta.csv").unlink()
    problems = validate_dataset(tmp_path)
    assert [(p.file, p.reason.split(":")[0]) for p in problems] == [
        (str(tmp_path), "no meta.csv"),
        ("data/a.csv", "the file has a header but no data rows"),
    ]


def test_clean_dataset_has_no_problems(tmp_path):
    write_dataset(
        [make_episode("a", "mounted", 30), make_episode("b", "jammed", 30)], tmp_path / "ds"
    )
    assert validate_dataset(tmp_path / "ds") == []


@pytest.mark.parametrize("missing", ["meta.csv", "data"])
def test_structural_problems(tmp_path, missing):
    write_dataset([make_episode("a", "mounted", 30)], tmp_path / "ds")
    target = tmp_path / "ds" / missing
    if missing == "data":
        (target / "a.csv").unlink()
        target.rmdir()
    else:
        target.unlink()
    (problem,) = validate_dataset(tmp_path / "ds")
    assert problem.file == str(tmp_path / "ds") and f"no {missing}" in problem.reason


@pytest.mark.parametrize("kind", ["folder", "dangling symlink", "symlink to a folder"])
def test_something_else_in_place_of_a_data_file_is_one_clear_error(tmp_path, kind):
    episodes = [make_episode(f"e{i}", o, 60, seed=i) for i, o in enumerate(["mounted", "jammed"])]
    root = write_dataset(episodes, tmp_path / "ds")
    path = root / "data" / "e1.csv"
    path.unlink()
    if kind == "folder":
        path.mkdir()
    elif kind == "dangling symlink":
        path.symlink_to(tmp_path / "gone.csv")
    else:
        (tmp_path / "dir").mkdir()
        path.symlink_to(tmp_path / "dir")
    problems = validate_dataset(root)
    assert len(problems) == 1, [str(p) for p in problems]
    (problem,) = problems
    assert problem.file == "data/e1.csv" and problem.severity == "error"
    expected = {
        "folder": "its data file is a folder",
        "dangling symlink": f"symbolic link to {tmp_path / 'gone.csv'}, which does not exist",
        "symlink to a folder": "symbolic link to",
    }[kind]
    assert expected in problem.reason and "expected a CSV file" in problem.reason
    assert "not listed" not in str(problem) and "does not exist" not in problem.reason.replace(
        "which does not exist", ""
    )
