"""Check a dataset folder completely: every episode, every problem, and the warnings.

It runs the loader's own checks (:mod:`collar_gym.data.loader`), but does not stop at the
first bad episode and reports unusable parts (a missing meta.csv) next to the rest.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from collar_gym.data.episode_file import FileCheck, read_episode_file
from collar_gym.data.errors import DataError
from collar_gym.data.layout import DATA_DIR, META_FILE
from collar_gym.data.matching import list_data_files, match_files, unlisted_message
from collar_gym.data.meta_csv import event_warnings, phase_problems, read_meta
from collar_gym.data.value_checks import DatasetRemarks

Severity = Literal["error", "warning"]


@dataclass(frozen=True)
class Problem:
    """One problem found in a dataset folder.

    :param file: the file concerned, relative to the dataset folder (the folder itself as given).
    :param reason: what is wrong and what was expected.
    :param row: the 1-based line in that file, header included, when one applies.
    :param column: the column concerned, when one applies.
    :param severity: ``error`` (the loader refuses it) or ``warning`` (it loads).
    """

    file: str
    reason: str
    row: int | None = None
    column: str | None = None
    severity: Severity = "error"

    def __str__(self) -> str:
        where = [self.file]
        if self.row is not None:
            where.append(f"line {self.row}")
        if self.column is not None:
            where.append(f"column {self.column!r}")
        return f"{', '.join(where)}: {self.reason}"


def validate_dataset(path: str | Path) -> list[Problem]:
    """Check every episode of a dataset folder and return every problem found.

    :param path: the folder holding ``meta.csv`` and ``data/``.
    :return: the problems, errors and warnings, in the order found (meta.csv first,
        then each episode in meta.csv's order, then unlisted files); empty when clean.
    """
    root = Path(path).expanduser()
    problems: list[Problem] = []
    rows = files = None
    try:
        rows = read_meta(root)
    except DataError as error:
        problems.append(_problem(error, root))
        if not root.is_dir():
            return problems
    try:
        files = list_data_files(root)
    except DataError as error:
        problems.append(_problem(error, root))
    if files is None:
        return problems
    if rows is None:  # without a usable meta.csv, still check every data file on its own
        for file in files.values():
            if file.suffix.lower() == ".csv":
                problems += _file_problems(file, root)
        return problems
    unlisted = match_files(rows, files, root)
    remarks = DatasetRemarks()
    for row in rows:
        problems += [_problem(e, root) for e in row.errors]
        if row.file is not None:
            check = read_episode_file(row.file)
            problems += _check_problems(check, root)
            if check.table is None:
                continue
            phases = phase_problems(row, check.table.time, root / META_FILE)
            problems += [_problem(e, root) for e in phases]
            events = event_warnings(row, check.table.time, root / META_FILE)
            problems += [_problem(w, root, "warning") for w in events]
            if not (row.errors or phases):  # an episode the loader would load
                period = row.period if row.period is not None else check.table.period
                remarks.add(period, check.derived_velocities, check.extra_names)
    problems += [Problem(DATA_DIR, line, severity="warning") for line in remarks.messages()]
    if unlisted:
        problems.append(Problem(DATA_DIR, unlisted_message(unlisted), severity="warning"))
    return problems


def _file_problems(file: Path, root: Path) -> list[Problem]:
    return _check_problems(read_episode_file(file), root)


def _check_problems(check: FileCheck, root: Path) -> list[Problem]:
    return [_problem(e, root) for e in check.errors] + [
        _problem(w, root, "warning") for w in check.warnings
    ]


def _problem(error: DataError, root: Path, severity: Severity = "error") -> Problem:
    file = str(root)
    if error.path is not None and error.path != root:
        try:
            file = error.path.relative_to(root).as_posix()
        except ValueError:
            file = str(error.path)
    return Problem(file, error.reason, error.row, error.column, severity)
