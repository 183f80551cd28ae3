"""Parsing ``meta.csv``: the id and label columns under their common names, the project's schema."""

from __future__ import annotations

import csv
import functools
import io
import json
import math
import re
from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from collar_gym.data.csvtext import delimiter_problem, parse_number, read_text
from collar_gym.data.episode import EVENTS, PHASES, Outcome
from collar_gym.data.errors import DataError
from collar_gym.data.layout import (
    DATA_DIR,
    EVENT_PREFIX,
    EXTRA_META_KEY,
    META_FILE,
    META_JSON_COLUMN,
    PHASE_COLUMNS,
    file_key,
)

#: Names accepted for the id column of meta.csv, in order of preference (case,
#: spaces, ``_`` and ``-`` ignored).
ID_COLUMNS: tuple[str, ...] = (
    "id", "sample_id", "sample", "sample_name", "episode_id", "episode", "file", "filename",
    "file_name", "name", "trial", "trial_id", "run", "run_id", "recording",
)  # fmt: skip
#: Names accepted for the label column of meta.csv, in order of preference.
LABEL_COLUMNS: tuple[str, ...] = (
    "outcome", "label", "labels", "class", "class_name", "result", "status", "target",
    "category", "state", "y",
)  # fmt: skip
#: Label spellings, compared lower-case with everything but letters removed.
LABEL_SPELLINGS: dict[str, Outcome] = {
    "mounted": Outcome.MOUNTED,
    "notmounted": Outcome.NOT_MOUNTED,
    "unmounted": Outcome.NOT_MOUNTED,
    "jammed": Outcome.JAMMED,
    "jam": Outcome.JAMMED,
}


@dataclass
class MetaRow:
    """One row of meta.csv, parsed, with the problems found on it."""

    line: int
    id: str
    outcome: Outcome | None = None
    source: str = "real"
    period: float | None = None
    phase_starts: dict[int, float] = field(default_factory=dict)
    events: dict[str, float] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)
    errors: list[DataError] = field(default_factory=list)
    file: Path | None = None


def _key(name: str) -> str:
    """A column name or label reduced to lower-case letters and digits, for matching."""
    return re.sub(r"[^0-9a-z]", "", name.lower())


def _outcome(cell: str) -> Outcome | None:
    """A label cell's outcome (:data:`LABEL_SPELLINGS`), None when it spells none."""
    return LABEL_SPELLINGS.get(re.sub(r"[^a-z]", "", cell.strip().lower()))


def _best_column(
    keys: list[str], rows: list[list[str]], aliases: Sequence[str], fits: Callable[[str], bool]
) -> int | None:
    """Of the columns named like one of ``aliases``, the one with the most cells that
    ``fits`` (asked only when two or more are named so), the first by the names' order on a
    tie; None when none is named so."""
    candidates = [keys.index(_key(a)) for a in aliases if _key(a) in keys]
    if len(candidates) < 2:
        return candidates[0] if candidates else None

    def fitting(col: int) -> int:
        return sum(len(fields) > col and fits(fields[col]) for fields in rows)

    return max(candidates, key=lambda col: (fitting(col), -candidates.index(col)))


def _label_column(keys: list[str], rows: list[list[str]]) -> int | None:
    """The label column (:data:`LABEL_COLUMNS`): the one whose cells spell outcomes (a
    numeric ``label`` beside a ``class`` of names loses)."""
    return _best_column(keys, rows, LABEL_COLUMNS, lambda cell: _outcome(cell) is not None)


def _id_column(keys: list[str], rows: list[list[str]], root: Path) -> int | None:
    """The id column (:data:`ID_COLUMNS`): the one whose cells name files of ``data/`` (a
    running number beside the file names loses)."""
    folder = root / DATA_DIR

    @functools.cache
    def names() -> frozenset[str]:
        # compared as the matching compares them (file_key): a data file named X1.CSV counts
        listed = folder.iterdir() if folder.is_dir() else ()
        return frozenset(file_key(p.name) for p in listed)

    return _best_column(
        keys, rows, ID_COLUMNS, lambda cell: file_key(f"{_id_of(cell)}.csv") in names()
    )


def _id_of(cell: str) -> str:
    """An id cell as a file stem: a folder part and a ``.csv`` suffix dropped."""
    name = cell.strip().replace("\\", "/").rsplit("/", 1)[-1]
    return name[:-4] if name.lower().endswith(".csv") else name


def read_meta(root: Path) -> list[MetaRow]:
    """Read ``meta.csv``: one :class:`MetaRow` per listed episode, problems attached to rows.

    :raises DataError: when the folder or meta.csv is missing or unusable as a whole.
    """
    if not root.is_dir():
        what = "a file, not a folder" if root.exists() else "no such folder"
        raise DataError(f"{what}: expected a dataset folder with meta.csv and data/", root)
    path = root / META_FILE
    if not path.is_file():
        raise DataError(
            f"no {META_FILE}: expected {META_FILE} listing each episode's id and outcome"
            + _nested_hint(root),
            root,
        )
    text = read_text(path)
    if not text.strip():
        raise DataError(
            "meta.csv is empty: expected a header with an id and an outcome column", path
        )
    problem = delimiter_problem(text.partition("\n")[0], path)
    if problem is not None:
        raise problem
    reader = csv.reader(io.StringIO(text))
    header = [h.strip() for h in next(reader)]
    if len(header) > 1 and header[-1] == "":
        header.pop()
    _check_names(header, path)
    keys = [_key(h) for h in header]
    lines = [(reader.line_num, fields) for fields in reader if any(f.strip() for f in fields)]
    id_col = _id_column(keys, [fields for _, fields in lines], root)
    label_col = _label_column(keys, [fields for _, fields in lines])
    for col, what, aliases in ((id_col, "id", ID_COLUMNS), (label_col, "label", LABEL_COLUMNS)):
        if col is None:
            raise DataError(
                f"no recognisable {what} column: expected one named {', '.join(aliases)} (any case); "
                f"found {', '.join(header)}",
                path, row=1,
            )  # fmt: skip
    rows = [_meta_row(line, fields, header, id_col, label_col, path) for line, fields in lines]
    if not rows:
        raise DataError("meta.csv has a header but lists no episodes", path, row=1)
    _mark_duplicates(rows, header[id_col], path)
    return rows


def _nested_hint(root: Path) -> str:
    """Where a dataset sits below ``root`` (a zip unpacked into a folder of its own), as a
    hint for the error; empty when there is none two levels down."""
    found = sorted(
        meta.parent for pattern in (f"*/{META_FILE}", f"*/*/{META_FILE}")
        for meta in root.glob(pattern) if (meta.parent / DATA_DIR).is_dir()
    )  # fmt: skip
    if not found:
        return ""
    listed = ", ".join(str(f) for f in found[:3]) + (", ..." if len(found) > 3 else "")
    return f"; a dataset folder lies below it: {listed} (pass that folder)"


def _check_names(header: list[str], path: Path) -> None:
    """Refuse a column without a name or a name given twice: its cells would land in
    ``meta['']`` (a pandas index written with ``index=True``) or overwrite each other."""
    for i, name in enumerate(header):
        if not name:
            raise DataError(
                f"column {i + 1} of the header has no name: expected a name for every column "
                "(a table index written by pandas? write it with index=False)",
                path, row=1,
            )  # fmt: skip
        n = header.count(name)
        if n > 1:
            raise DataError(
                f"the header names column {name!r} {n} times: expected each name once",
                path, row=1, column=name,
            )  # fmt: skip


def _meta_row(line, fields, header, id_col, label_col, path) -> MetaRow:
    if len(fields) == len(header) + 1 and fields[-1].strip() == "":
        fields = fields[:-1]
    row = MetaRow(line=line, id="")
    if len(fields) != len(header):
        row.errors.append(
            DataError(f"the row has {len(fields)} fields: the header has {len(header)}", path, line)
        )
        fields = fields + [""] * (len(header) - len(fields))
    row.id = _id_of(fields[id_col])
    if not row.id:
        row.errors.append(
            DataError("empty id: expected the stem of a file in data/", path, line, header[id_col])
        )
    label = fields[label_col].strip()
    row.outcome = _outcome(label)
    if row.outcome is None:
        what = "empty label" if not label else f"unknown label {label!r}"
        row.errors.append(DataError(
            f"{what}: expected mounted, not_mounted or jammed (any case; spaces, '_' or '-' between words)",
            path, line, header[label_col],
        ))  # fmt: skip
    for j, name in enumerate(header):
        cell = fields[j].strip()
        if j in (id_col, label_col) or not cell:
            continue
        _project_field(row, name, cell, path)
    starts = [row.phase_starts[c] for c in sorted(row.phase_starts)]
    if starts != sorted(starts):
        row.errors.append(
            DataError(
                "phase starts are out of order: expected alignment, backspin, screwing", path, line
            )
        )
    return row


def _data_file(row: MetaRow) -> str:
    """The row's data file as the messages name it, ``data/<name>``."""
    return f"{DATA_DIR}/{row.file.name if row.file is not None else row.id + '.csv'}"


def phase_problems(row: MetaRow, time: np.ndarray, path: Path) -> list[DataError]:
    """The row's phase starts against its data file's time stamps: per-step phase labels
    (:func:`~collar_gym.data.load_dataset`) cover every sample, so the first filled start
    must be at or before the first sample (else the samples before it would be labelled
    with a phase meta.csv leaves empty), and every filled start at or before the last
    (else a phase meta.csv fills has no sample: a start in milliseconds?).

    :param row: the parsed meta.csv row, its data file matched.
    :param time: the data file's time stamps (seconds, increasing).
    :param path: meta.csv, for the errors.
    :return: one error per bad start, naming the line and the phase column.
    """
    if not row.phase_starts:
        return []
    errors = []
    where = _data_file(row)
    first = min(row.phase_starts)
    if row.phase_starts[first] > time[0]:
        empty = ", ".join(PHASE_COLUMNS[:first])
        hint = f" ({empty} empty)" if empty else ""
        errors.append(DataError(
            f"{PHASES[first]} starts at {row.phase_starts[first]!r} s, after the first sample of "
            f"{where} ({float(time[0])!r} s): the samples before it would have no phase{hint}; "
            "expected the first phase to start at or before the first sample",
            path, row.line, PHASE_COLUMNS[first],
        ))  # fmt: skip
    for code, start in sorted(row.phase_starts.items()):
        if start > time[-1]:
            errors.append(DataError(
                f"{PHASES[code]} starts at {start!r} s, after the last sample of {where} "
                f"({float(time[-1])!r} s): no sample would be in it; expected seconds within "
                "the recording",
                path, row.line, PHASE_COLUMNS[code],
            ))  # fmt: skip
    return errors


def event_warnings(row: MetaRow, time: np.ndarray, path: Path) -> list[DataError]:
    """The row's event times outside its data file's recording (a time in milliseconds, or
    on another clock?): loaded as they are, but an environment waits for a first contact
    after the last sample in vain.

    :param row: the parsed meta.csv row, its data file matched.
    :param time: the data file's time stamps (seconds, increasing).
    :param path: meta.csv, for the warnings.
    :return: one warning per event outside ``[time[0], time[-1]]``, naming the line and column.
    """
    where = _data_file(row)
    return [
        DataError(
            f"event {name} at {at!r} s is outside the recording of {where} "
            f"({float(time[0])!r} to {float(time[-1])!r} s): expected seconds on the data "
            "file's clock",
            path,
            row.line,
            name if name in EVENTS else EVENT_PREFIX + name,
        )
        for name, at in row.events.items()
        if not time[0] <= at <= time[-1]
    ]


_RESERVED = f"reserved for the data files' extra columns (episode.meta[{EXTRA_META_KEY!r}])"


def _project_field(row: MetaRow, name: str, cell: str, path: Path) -> None:
    """One cell of meta.csv beyond id and label: the project's schema, else free metadata."""
    lower = name.lower()
    if lower == "source":
        row.source = cell
    elif lower == META_JSON_COLUMN:
        try:
            value = json.loads(cell)
        except json.JSONDecodeError as error:
            value, reason = None, f"not valid JSON ({error.msg} at character {error.pos})"
        else:
            reason = "" if isinstance(value, dict) else "not a JSON object"
            if not reason and EXTRA_META_KEY in value:
                reason = f"holds the key {EXTRA_META_KEY!r}, {_RESERVED}"
        if reason:
            row.errors.append(
                DataError(f"{reason}: expected a JSON object of metadata", path, row.line, name)
            )
        else:
            row.meta.update(value)
    elif (
        lower == "period"
        or lower in PHASE_COLUMNS
        or lower in EVENTS
        or lower.startswith(EVENT_PREFIX)
    ):
        number = parse_number(cell)
        if number is None or not math.isfinite(number) or (lower == "period" and number <= 0):
            expected = (
                "a positive number of seconds"
                if lower == "period"
                else "a finite number of seconds"
            )
            row.errors.append(DataError(f"{cell!r} is not {expected}", path, row.line, name))
        elif lower == "period":
            row.period = number
        elif lower in PHASE_COLUMNS:
            row.phase_starts[PHASE_COLUMNS.index(lower)] = number
        else:
            row.events[lower.removeprefix(EVENT_PREFIX)] = number
    elif name == EXTRA_META_KEY:
        row.errors.append(
            DataError(f"the column name is {_RESERVED}: rename the column", path, row.line, name)
        )
    else:
        row.meta[name] = cell


def _mark_duplicates(rows: list[MetaRow], id_name: str, path: Path) -> None:
    lines: dict[str, list[int]] = defaultdict(list)
    for row in rows:
        if row.id:
            lines[row.id].append(row.line)
    for row in rows:
        where = lines.get(row.id, [])
        if len(where) > 1:
            row.errors.append(DataError(
                f"duplicate id {row.id!r}: listed on lines {', '.join(map(str, where))}; ids must be unique",
                path, row.line, id_name,
            ))  # fmt: skip
