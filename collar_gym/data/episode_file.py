"""Parsing one episode's data file (``data/<id>.csv``) into its table, with every problem found."""

from __future__ import annotations

import csv
import io
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from collar_gym.data.channels import (
    ANGLE_CHANNELS,
    CHANNELS,
    COLUMNS,
    POSE_CHANNELS,
    VELOCITY_CHANNELS,
)
from collar_gym.data.csvtext import delimiter_problem, parse_number, read_text
from collar_gym.data.errors import DataError
from collar_gym.data.layout import ExtraColumns
from collar_gym.data.value_checks import Problems, check_values, sampling_warnings

_HEADER_DOC = ",".join(COLUMNS)
_ANGLES = [CHANNELS.index(c) for c in ANGLE_CHANNELS]
_POSE = [CHANNELS.index(c) for c in POSE_CHANNELS]
_VELOCITIES = [CHANNELS.index(c) for c in VELOCITY_CHANNELS]


@dataclass
class EpisodeTable:
    """The parsed content of one data file."""

    time: np.ndarray
    signals: np.ndarray
    period: float
    extra: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass
class FileCheck:
    """The outcome of reading one data file: its table when it is usable, and the problems.

    :param derived_velocities: whether the file had no velocity column, so that the
        table's velocities are the pose's derivative (:func:`pose_velocities`).
    :param extra_names: the file's columns beyond the layout's, in header order.
    """

    table: EpisodeTable | None
    errors: list[DataError] = field(default_factory=list)
    warnings: list[DataError] = field(default_factory=list)
    derived_velocities: bool = False
    extra_names: tuple[str, ...] = ()


def read_episode_file(path: Path, extra_columns: ExtraColumns = "ignore") -> FileCheck:
    """Read and check one data file, collecting every problem found in it.

    :param path: the CSV file.
    :param extra_columns: ``"keep"`` to parse the columns beyond the 19 into the table's ``extra``.
    :return: the table (None when the file has errors), the errors and the warnings.
    """
    try:
        text = read_text(path)
    except DataError as error:
        return FileCheck(None, [error])
    if not text.strip():
        empty = f"the file is empty: expected the header {_HEADER_DOC} and data rows"
        return FileCheck(None, [DataError(empty, path)])
    header, _, body = text.partition("\n")
    problem = delimiter_problem(header, path)
    if problem is not None:
        return FileCheck(None, [problem])
    names, header_errors = _parse_header(header, path)
    if header_errors:
        return FileCheck(None, header_errors)
    if not body.strip():
        return FileCheck(None, [DataError("the file has a header but no data rows", path, row=1)])
    derive = not any(c in names for c in VELOCITY_CHANNELS)
    wanted = [c for c in COLUMNS if c in names]
    columns = [names.index(c) for c in wanted]
    problems = Problems(path)
    parsed = _parse_fast(body, len(names), columns)
    if parsed is None:
        parsed = _parse_slow(body, names, wanted, columns, problems)
    values, reported, lines = parsed
    if derive:  # zeros in place of the velocities until the pose is checked and unwrapped
        at = [COLUMNS.index(c) for c in VELOCITY_CHANNELS]
        values = np.insert(values, [at[0]] * len(at), 0.0, axis=1)
        if reported is not None:
            reported = np.insert(reported, [at[0]] * len(at), False, axis=1)
    table = EpisodeTable(*check_values(values, reported, lines, problems))
    errors = problems.close()
    if errors:
        return FileCheck(None, errors)
    table.signals[:, _ANGLES] = unwrap_angles(table.signals[:, _ANGLES])
    if derive:
        table.signals[:, _VELOCITIES] = pose_velocities(table.signals[:, _POSE], table.time)
    warns = sampling_warnings(table.time, lines, path)
    extra_names = tuple(n for n in names if n not in COLUMNS)
    if extra_columns == "keep" and extra_names:
        table.extra = _parse_extra(body, names)
    return FileCheck(table, [], warns, derive, extra_names)


def pose_velocities(pose: np.ndarray, time: np.ndarray) -> np.ndarray:
    """The pose's velocities (mm/s and degrees/s), for a file that records none: central
    differences over the time stamps (one-sided at the ends), as numpy's ``gradient``."""
    if len(time) < 2:
        return np.zeros_like(pose)
    return np.gradient(pose.astype(np.float64), time, axis=0).astype(pose.dtype)


def unwrap_angles(angles: np.ndarray) -> np.ndarray:
    """Angle columns (T, k) in degrees with their 360-degree wraps removed.

    The controller reports each Euler angle in (-180, 180]: a turn past 180 jumps by 360
    between two samples 12 ms apart, which no robot turns, so a step of more than 180 is
    taken as a wrap (numpy's ``unwrap``). A continuous angle comes back bit for bit.
    """
    unwrapped = np.unwrap(angles.astype(np.float64), period=360.0, axis=0).astype(angles.dtype)
    return np.where(unwrapped == angles, angles, unwrapped)  # -0.0 stays -0.0, not 0.0 + -0.0


def _parse_header(header: str, path: Path) -> tuple[list[str], list[DataError]]:
    """Lower-case column names (a trailing empty one dropped) and the header's problems."""
    fields = next(csv.reader([header])) if '"' in header else header.split(",")
    names = [f.strip().strip("\"'").strip().lower() for f in fields]
    if len(names) > 1 and names[-1] == "":
        names.pop()  # trailing comma of the lab's recording code
    errors = []
    for i, name in enumerate(names):
        if not name:
            errors.append(DataError(f"column {i + 1} of the header has no name", path, row=1))
    for name, n in Counter(names).items():
        if name and n > 1:
            errors.append(
                DataError(f"the header names column {name!r} {n} times", path, row=1, column=name)
            )
    missing = [c for c in COLUMNS if c not in names]
    if set(missing) == set(VELOCITY_CHANNELS):
        missing = []  # no velocity column at all: derived from the pose
    if missing:
        s = "s" if len(missing) > 1 else ""
        errors.append(DataError(
            f"missing required column{s} {', '.join(missing)}: expected the columns "
            f"{_HEADER_DOC} (any order, any case); found {','.join(names)}",
            path, row=1, column=missing[0],
        ))  # fmt: skip
    return names, errors


def _parse_fast(body: str, n_fields: int, columns: list[int]):
    """numpy's C parser, after a vectorised check of every row's field count.

    :return: (values (T, len(columns)) float64, reported mask, file line of each row), or None when
        the file needs the slow path (quotes, wrong field counts, unparsable cells).
    """
    if '"' in body:
        return None
    data = body.encode()
    if not data.endswith(b"\n"):
        data += b"\n"
    buf = np.frombuffer(data, dtype=np.uint8)
    ends = np.flatnonzero(buf == 10)
    starts = np.r_[0, ends[:-1] + 1]
    commas = np.diff(np.r_[0, np.searchsorted(np.flatnonzero(buf == 44), ends)])
    filled = ends > starts
    trailing = buf[np.maximum(ends - 1, 0)] == 44
    ok = (commas == n_fields - 1) | ((commas == n_fields) & trailing)
    if not np.all(ok | ~filled):
        return None
    lines = np.flatnonzero(filled) + 2  # line 1 is the header
    try:
        values = np.loadtxt(
            io.BytesIO(data),
            delimiter=",",
            comments=None,
            usecols=columns,
            dtype=np.float64,
            ndmin=2,
        )
    except ValueError:
        return None
    if values.shape[0] != lines.size:
        return None
    return values, None, lines


def _parse_slow(
    body: str, names: list[str], wanted: list[str], columns: list[int], problems: Problems
):
    """The csv module, cell by cell: reports every bad row and cell (bad cells become NaN)."""
    n = len(names)
    rows, lines = [], []
    reader = csv.reader(io.StringIO(body))
    for fields in reader:
        if not any(f.strip() for f in fields):
            continue  # a blank line, or one of spaces
        line = reader.line_num + 1
        if len(fields) != n and fields[-1].strip() == "":
            fields.pop()  # the trailing comma of the lab's recording code, spaces around it or not
        if len(fields) != n:
            problems.add(
                "rows with a wrong field count",
                f"the row has {len(fields)} fields: the header has {n}",
                line,
            )
        rows.append(fields)
        lines.append(line)
    values = np.full((len(rows), len(wanted)), np.nan)
    reported = np.zeros(values.shape, dtype=bool)
    for r, fields in enumerate(rows):
        for j, c in enumerate(columns):
            if c >= len(fields):
                reported[r, j] = True
                continue
            number = parse_number(fields[c])
            if number is None:
                reported[r, j] = True
                cell = fields[c].strip()
                what = "an empty cell" if not cell else f"{cell!r} is not a number"
                problems.add("non-numeric cells", f"{what}: expected a number", lines[r], wanted[j])
            else:
                values[r, j] = number
    return values, reported, np.asarray(lines, dtype=np.int64)


def _parse_extra(body: str, names: list[str]) -> dict[str, np.ndarray]:
    """The extra columns, each a float64 array, or a str array when not all numeric."""
    rows = [f for f in csv.reader(io.StringIO(body)) if any(c.strip() for c in f)]
    extra = {}
    for j, name in enumerate(names):
        if name in COLUMNS:
            continue
        cells = [f[j].strip() for f in rows]
        try:
            extra[name] = np.array(cells, dtype=np.float64)
        except ValueError:
            extra[name] = np.array(cells)
    return extra
