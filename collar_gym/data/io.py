"""Reading and writing datasets in the public collar dataset's layout.

A dataset is a folder::

    meta.csv        one row per episode: its id and outcome (and the optional fields below)
    data/<id>.csv   one file per episode, the 19 columns time,x,y,z,...,vrotz

**Tolerant** where real files vary: column names in any case and any order, an empty
trailing column from a trailing comma, a UTF-8 byte-order mark, CRLF line ends, blank
lines, extra columns (ignored by default; ``extra_columns="keep"`` stores each one in
``episode.meta["extra"][name]`` as a float64 array, or a str array when it is not
numeric); the id column of ``meta.csv`` under common names (:data:`ID_COLUMNS`, values
with or without ``.csv``) matched to the file stems (exactly, else ignoring case); the
label column under common names (:data:`LABEL_COLUMNS`) and spellings (``Mounted``,
``MOUNTED``, ``not mounted``, ``NotMounted``, ``Jammed``...). A file in ``data/`` that
``meta.csv`` does not list is reported by name (:attr:`LoadReport.unlisted`) and not used.
Columns of ``meta.csv`` that are neither the id, the label nor the project's schema below
go into ``episode.meta`` as strings, under their header name.

**Strict** where the data is wrong: every such problem is a :class:`DataError` naming the
file, the line and the column, and what was expected.

**The project's meta.csv schema**, written by :func:`write_dataset` and read back exactly:

========================= ===========================================================
``id``                    the episode id, the stem of its data file
``outcome``               ``mounted``, ``not_mounted`` or ``jammed``
``source``                where it comes from (``real``, ``sim``...); default ``real``
``period``                the nominal sample period in seconds; default: median time step
``alignment_start``,      seconds at which each phase starts (empty when the phase is
``backspin_start``,       absent); the per-step phase labels are rebuilt from them, and
``screwing_start``        an episode has phase labels when any of the three is filled
``first_contact``,        event times in seconds, empty when absent
``thread_engagement``,
``jam_onset``
``event_<name>``          any other event of :attr:`Episode.events`
``meta``                  ``episode.meta`` as a JSON object (simulation conditions...)
========================= ===========================================================

Data files are written with ``repr`` for time (float64, exact) and ``%.9g`` for the
float32 signals, which reads back bit for bit.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
import shutil
import warnings
from collections import Counter, defaultdict
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from collar_gym.data.channels import CHANNELS, COLUMNS
from collar_gym.data.dataset import Dataset
from collar_gym.data.episode import EVENTS, PHASES, SAMPLE_PERIOD, Episode, Outcome
from collar_gym.data.errors import DataError

OnError = Literal["raise", "skip"]
ExtraColumns = Literal["ignore", "keep"]

META_FILE = "meta.csv"
DATA_DIR = "data"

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
#: Phase-boundary columns of the project's schema, by phase code.
PHASE_COLUMNS: tuple[str, ...] = tuple(f"{p}_start" for p in PHASES)
EVENT_PREFIX = "event_"
META_JSON_COLUMN = "meta"

#: A step further than this factor from the median step counts as irregular sampling.
IRREGULAR_STEP = 0.5
#: Problems of one kind listed per file before the rest are counted in one line.
MAX_LISTED = 10

_HEADER_DOC = ",".join(COLUMNS)
_OTHER_DELIMITERS = ((";", "semicolons (';')"), ("\t", "tabs"), ("|", "bars ('|')"))


@dataclass
class LoadReport:
    """What a load left out, and why.

    :param skipped: (episode id, or ``meta.csv line N`` without one; reason) for each
        episode left out with ``on_error="skip"``.
    :param unlisted: names of files in ``data/`` that meta.csv does not list (not loaded).
    :param warnings: other remarks that did not stop the load (irregular sampling...).
    """

    skipped: list[tuple[str, str]] = field(default_factory=list)
    unlisted: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    @property
    def clean(self) -> bool:
        return not (self.skipped or self.unlisted or self.warnings)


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


@dataclass
class EpisodeTable:
    """The parsed content of one data file."""

    time: np.ndarray
    signals: np.ndarray
    period: float
    extra: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass
class FileCheck:
    """The outcome of reading one data file: its table when it is usable, and the problems."""

    table: EpisodeTable | None
    errors: list[DataError] = field(default_factory=list)
    warnings: list[DataError] = field(default_factory=list)


class _Problems:
    """Collects the problems of one file, listing at most :data:`MAX_LISTED` of each kind."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.errors: list[DataError] = []
        self._count: Counter[str] = Counter()

    def add(
        self, kind: str, message: str, row: int | None = None, column: str | None = None
    ) -> None:
        self._count[kind] += 1
        if self._count[kind] <= MAX_LISTED:
            self.errors.append(DataError(message, self.path, row, column))

    def close(self) -> list[DataError]:
        for kind, n in self._count.items():
            if n > MAX_LISTED:
                self.errors.append(DataError(f"{n - MAX_LISTED} more {kind} not listed", self.path))
        return self.errors


# --------------------------------------------------------------------------- shared checks


def _delimiter_problem(header: str, path: Path) -> DataError | None:
    """A header without commas but with another separator: the file uses another delimiter."""
    if "," in header:
        return None
    for delimiter, name in _OTHER_DELIMITERS:
        if delimiter in header:
            return DataError(f"fields are separated by {name}: expected commas (',')", path, row=1)
    return None


def _read_text(path: Path) -> str:
    """A file's text without byte-order mark and with ``\\n`` line ends."""
    try:
        raw = path.read_bytes()
    except OSError as error:
        raise DataError(f"cannot read the file: {error.strerror}", path) from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        raise DataError(
            f"not a UTF-8 text file (undecodable byte at offset {error.start}): expected CSV text",
            path,
        ) from None
    return text.replace("\r\n", "\n").replace("\r", "\n") if "\r" in text else text


def _key(name: str) -> str:
    """A column name or label reduced to lower-case letters and digits, for matching."""
    return re.sub(r"[^0-9a-z]", "", name.lower())


def _number(cell: str) -> float | None:
    """The cell as a float, or None when it is not a number (what numpy's parser accepts)."""
    if "_" in cell:
        return None
    try:
        return float(cell)
    except ValueError:
        return None


# --------------------------------------------------------------------------- data files


def read_episode_file(path: Path, extra_columns: ExtraColumns = "ignore") -> FileCheck:
    """Read and check one data file, collecting every problem found in it.

    :param path: the CSV file.
    :param extra_columns: ``"keep"`` to parse the columns beyond the 19 into the table's ``extra``.
    :return: the table (None when the file has errors), the errors and the warnings.
    """
    try:
        text = _read_text(path)
    except DataError as error:
        return FileCheck(None, [error])
    if not text.strip():
        empty = f"the file is empty: expected the header {_HEADER_DOC} and data rows"
        return FileCheck(None, [DataError(empty, path)])
    header, _, body = text.partition("\n")
    problem = _delimiter_problem(header, path)
    if problem is not None:
        return FileCheck(None, [problem])
    names, header_errors = _parse_header(header, path)
    if header_errors:
        return FileCheck(None, header_errors)
    if not body.strip():
        return FileCheck(None, [DataError("the file has a header but no data rows", path, row=1)])
    columns = [names.index(c) for c in COLUMNS]
    problems = _Problems(path)
    parsed = _parse_fast(body, len(names), columns)
    if parsed is None:
        parsed = _parse_slow(body, names, columns, problems)
    values, reported, lines = parsed
    table = _check_values(values, reported, lines, problems)
    errors = problems.close()
    if errors:
        return FileCheck(None, errors)
    warns = _sampling_warnings(table.time, lines, path)
    if extra_columns == "keep" and len(names) > len(COLUMNS):
        table.extra = _parse_extra(body, names)
    return FileCheck(table, [], warns)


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

    :return: (values (T, 19) float64, reported mask, file line of each row), or None when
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


def _parse_slow(body: str, names: list[str], columns: list[int], problems: _Problems):
    """The csv module, cell by cell: reports every bad row and cell (bad cells become NaN)."""
    n = len(names)
    rows, lines = [], []
    reader = csv.reader(io.StringIO(body))
    for fields in reader:
        if not fields:
            continue
        line = reader.line_num + 1
        if len(fields) == n + 1 and fields[-1] == "":
            fields.pop()
        if len(fields) != n:
            problems.add(
                "rows with a wrong field count",
                f"the row has {len(fields)} fields: the header has {n}",
                line,
            )
        rows.append(fields)
        lines.append(line)
    values = np.full((len(rows), len(COLUMNS)), np.nan)
    reported = np.zeros(values.shape, dtype=bool)
    for r, fields in enumerate(rows):
        for j, c in enumerate(columns):
            if c >= len(fields):
                reported[r, j] = True
                continue
            number = _number(fields[c])
            if number is None:
                reported[r, j] = True
                cell = fields[c].strip()
                what = "an empty cell" if not cell else f"{cell!r} is not a number"
                problems.add(
                    "non-numeric cells", f"{what}: expected a number", lines[r], COLUMNS[j]
                )
            else:
                values[r, j] = number
    return values, reported, np.asarray(lines, dtype=np.int64)


def _check_values(
    values: np.ndarray, reported, lines: np.ndarray, problems: _Problems
) -> EpisodeTable:
    """NaN and infinity, time that does not increase, values beyond float32."""
    bad = ~np.isfinite(values)
    if reported is not None:
        bad &= ~reported
    for r, c in np.argwhere(bad):
        kind = "NaN" if np.isnan(values[r, c]) else "infinity"
        problems.add(
            "NaN or infinite values",
            f"{kind} is not allowed: expected a finite number",
            int(lines[r]),
            COLUMNS[c],
        )
    time = values[:, 0]
    for i in np.flatnonzero(np.diff(time) <= 0):
        problems.add(
            "times that do not increase",
            f"time {float(time[i + 1])!r} does not increase from {float(time[i])!r} on line {lines[i]}: "
            "time must grow strictly from row to row",
            int(lines[i + 1]), "time",
        )  # fmt: skip
    with np.errstate(over="ignore"):
        signals = values[:, 1:].astype(np.float32)
    for r, c in np.argwhere(np.isfinite(values[:, 1:]) & ~np.isfinite(signals)):
        problems.add(
            "values beyond float32",
            f"{float(values[r, c + 1])!r} does not fit a float32",
            int(lines[r]),
            CHANNELS[c],
        )
    steps = np.diff(time)
    period = float(np.median(steps)) if steps.size and np.all(steps > 0) else SAMPLE_PERIOD
    return EpisodeTable(time=np.ascontiguousarray(time), signals=signals, period=period)


def _sampling_warnings(time: np.ndarray, lines: np.ndarray, path: Path) -> list[DataError]:
    """A warning when some time steps stray far from the median step."""
    steps = np.diff(time)
    if steps.size < 2:
        return []
    median = float(np.median(steps))
    irregular = np.flatnonzero(np.abs(steps - median) > IRREGULAR_STEP * median)
    if not irregular.size:
        return []
    first = int(irregular[0])
    return [DataError(
        f"irregular sampling: {irregular.size} of {steps.size} time steps differ from the median "
        f"step {median:.6g} s by more than {IRREGULAR_STEP:.0%} (first: {steps[first]:.6g} s)",
        path, row=int(lines[first + 1]), column="time",
    )]  # fmt: skip


def _parse_extra(body: str, names: list[str]) -> dict[str, np.ndarray]:
    """The extra columns, each a float64 array, or a str array when not all numeric."""
    rows = [f for f in csv.reader(io.StringIO(body)) if f]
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


# --------------------------------------------------------------------------- meta.csv


def _match_column(header_keys: list[str], aliases: Iterable[str]) -> int | None:
    for alias in aliases:
        if _key(alias) in header_keys:
            return header_keys.index(_key(alias))
    return None


def read_meta(root: Path) -> list[MetaRow]:
    """Read ``meta.csv``: one :class:`MetaRow` per listed episode, problems attached to rows.

    :raises DataError: when the folder or meta.csv is missing or unusable as a whole.
    """
    if not root.is_dir():
        raise DataError("no such folder: expected a dataset folder with meta.csv and data/", root)
    path = root / META_FILE
    if not path.is_file():
        raise DataError(
            f"no {META_FILE}: expected {META_FILE} listing each episode's id and outcome", root
        )
    text = _read_text(path)
    if not text.strip():
        raise DataError(
            "meta.csv is empty: expected a header with an id and an outcome column", path
        )
    problem = _delimiter_problem(text.partition("\n")[0], path)
    if problem is not None:
        raise problem
    reader = csv.reader(io.StringIO(text))
    header = [h.strip() for h in next(reader)]
    if len(header) > 1 and header[-1] == "":
        header.pop()
    keys = [_key(h) for h in header]
    id_col = _match_column(keys, ID_COLUMNS)
    label_col = _match_column(keys, LABEL_COLUMNS)
    for col, what, aliases in ((id_col, "id", ID_COLUMNS), (label_col, "label", LABEL_COLUMNS)):
        if col is None:
            raise DataError(
                f"no recognisable {what} column: expected one named {', '.join(aliases)} (any case); "
                f"found {', '.join(header)}",
                path, row=1,
            )  # fmt: skip
    rows = []
    for fields in reader:
        if not any(f.strip() for f in fields):
            continue
        rows.append(_meta_row(reader.line_num, fields, header, id_col, label_col, path))
    if not rows:
        raise DataError("meta.csv has a header but lists no episodes", path, row=1)
    _mark_duplicates(rows, header[id_col], path)
    return rows


def _meta_row(line, fields, header, id_col, label_col, path) -> MetaRow:
    if len(fields) == len(header) + 1 and fields[-1].strip() == "":
        fields = fields[:-1]
    row = MetaRow(line=line, id="")
    if len(fields) != len(header):
        row.errors.append(
            DataError(f"the row has {len(fields)} fields: the header has {len(header)}", path, line)
        )
        fields = fields + [""] * (len(header) - len(fields))
    raw_id = fields[id_col].strip().replace("\\", "/").rsplit("/", 1)[-1]
    row.id = raw_id[:-4] if raw_id.lower().endswith(".csv") else raw_id
    if not row.id:
        row.errors.append(
            DataError("empty id: expected the stem of a file in data/", path, line, header[id_col])
        )
    label = fields[label_col].strip()
    row.outcome = LABEL_SPELLINGS.get(re.sub(r"[^a-z]", "", label.lower()))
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
        number = _number(cell)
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


# --------------------------------------------------------------------------- data/ folder


def list_data_files(root: Path) -> dict[str, Path]:
    """Every entry of ``data/`` by name.

    :raises DataError: when there is no ``data/`` folder.
    """
    folder = root / DATA_DIR
    if not folder.is_dir():
        raise DataError(
            f"no {DATA_DIR}/ folder: expected {DATA_DIR}/<id>.csv for each episode", root
        )
    return {p.name: p for p in sorted(folder.iterdir())}


def match_files(rows: list[MetaRow], files: dict[str, Path], root: Path) -> list[str]:
    """Set each row's data file (a missing one becomes a row error).

    :return: the names of the entries of ``data/`` that no row lists, sorted.
    """
    by_lower = defaultdict(list)
    for name in files:
        by_lower[name.lower()].append(name)
    used = set()
    for row in rows:
        if not row.id:
            continue
        name = f"{row.id}.csv"
        if name not in files and len(by_lower.get(name.lower(), [])) == 1:
            name = by_lower[name.lower()][0]
        if name in files and files[name].is_file():
            row.file = files[name]
            used.add(name)
        elif name in files:  # there, but no readable file: say what is in its place, once
            used.add(name)
            row.errors.append(DataError(
                f"episode {row.id!r} (line {row.line} of meta.csv): {_not_a_file(files[name])}",
                files[name],
            ))  # fmt: skip
        else:
            row.errors.append(DataError(
                f"episode {row.id!r} is listed on line {row.line} of meta.csv but its data file "
                f"{DATA_DIR}/{row.id}.csv does not exist",
                root / DATA_DIR / f"{row.id}.csv",
            ))  # fmt: skip
    return [n + ("/" if files[n].is_dir() else "") for n in files if n not in used]


def _not_a_file(path: Path) -> str:
    """What stands where a data file should be, when it is not a regular file."""
    if path.is_symlink():
        target = os.readlink(path)
        if not path.exists():
            return f"its data file is a symbolic link to {target}, which does not exist: expected a CSV file"
        what = "a folder" if path.is_dir() else "not a regular file"
        return f"its data file is a symbolic link to {target}, {what}: expected a CSV file"
    what = "a folder" if path.is_dir() else "not a regular file (a device, socket or pipe)"
    return f"its data file is {what}: expected a CSV file"


def unlisted_message(names: list[str]) -> str:
    """The warning for data files that meta.csv does not list."""
    return f"{len(names)} file(s) in {DATA_DIR}/ not listed in meta.csv, not loaded: {', '.join(names)}"


# --------------------------------------------------------------------------- loading


def load_dataset(
    path: str | Path,
    *,
    on_error: OnError = "raise",
    cache: bool = True,
    extra_columns: ExtraColumns = "ignore",
    cache_key: Literal["stat", "content"] | None = None,
) -> Dataset:
    """Load a dataset folder in the public layout.

    The episodes' arrays are read-only; with ``cache`` they are views into one
    memory-mapped file shared by every process that loads the same folder.

    :param path: the folder holding ``meta.csv`` and ``data/``.
    :param on_error: ``"raise"`` stops at the first bad episode with its :class:`DataError`;
        ``"skip"`` loads the others and lists each skipped one with its reason in ``report``.
    :param cache: reuse (or build) the binary cache of this folder (:mod:`collar_gym.data.cache`).
        A broken cache entry is rebuilt from the CSV files with a warning.
    :param cache_key: what tells that a data file changed: ``"stat"`` (its size and
        modification time: fast, but an in-place edit keeping both is served stale) or
        ``"content"`` (its bytes: every file is read on each load); None:
        ``$COLLAR_GYM_CACHE_KEY``, else ``"stat"``.
    :param extra_columns: ``"ignore"`` columns beyond the 19, or ``"keep"`` them in
        ``episode.meta["extra"]``.
    :return: the episodes in meta.csv's order, with a :class:`LoadReport` as ``report``.
    :raises DataError: for a missing or unusable folder, meta.csv or data/, and in strict mode
        for the first bad episode.
    """
    if on_error not in ("raise", "skip"):
        raise ValueError(f"on_error={on_error!r}: expected 'raise' or 'skip'")
    if extra_columns not in ("ignore", "keep"):
        raise ValueError(f"extra_columns={extra_columns!r}: expected 'ignore' or 'keep'")
    from collar_gym.data.cache import DatasetCache  # the cache builds on this module

    root = Path(path).expanduser()
    store = (
        DatasetCache(root, {"on_error": on_error, "extra_columns": extra_columns}, cache_key)
        if cache
        else None
    )
    dataset = store.load() if store is not None else None
    if dataset is None:
        dataset = _parse_dataset(root, on_error, extra_columns)
        dataset = store.store(dataset) if store is not None else read_only(dataset)
    _warn(dataset.report)
    return dataset


def _parse_dataset(root: Path, on_error: OnError, extra_columns: ExtraColumns) -> Dataset:
    rows = read_meta(root)
    report = LoadReport(unlisted=match_files(rows, list_data_files(root), root))
    episodes = []
    for row in rows:
        errors = row.errors
        check = None
        if not errors:
            check = read_episode_file(row.file, extra_columns)
            errors = check.errors
        if errors:
            if on_error == "raise":
                raise errors[0]
            more = f" (and {len(errors) - 1} more problems)" if len(errors) > 1 else ""
            report.skipped.append((row.id or f"meta.csv line {row.line}", f"{errors[0]}{more}"))
            continue
        report.warnings.extend(str(w) for w in check.warnings)
        episodes.append(_episode(row, check.table))
    return Dataset(episodes, root=str(root), report=report)


def _episode(row: MetaRow, table: EpisodeTable) -> Episode:
    phases = None
    if row.phase_starts:
        phases = np.zeros(table.time.shape, dtype=np.int8)
        for code, start in sorted(row.phase_starts.items()):
            phases[table.time >= start] = code
    meta = dict(row.meta)
    if table.extra:
        meta["extra"] = table.extra
    return Episode(
        id=row.id, outcome=row.outcome, signals=table.signals, time=table.time, channels=CHANNELS,
        period=row.period if row.period is not None else table.period, phases=phases,
        events=row.events, source=row.source, meta=meta,
    )  # fmt: skip


def read_only(dataset: Dataset) -> Dataset:
    """Mark every episode's arrays read-only, as loaded episodes are (in place)."""
    for episode in dataset:
        for array in (episode.signals, episode.time, episode.phases):
            if array is not None:
                array.flags.writeable = False
    return dataset


def _warn(report: LoadReport | None) -> None:
    if report is None:
        return
    if report.skipped:
        warnings.warn(
            f"skipped {len(report.skipped)} bad episode(s): see dataset.report.skipped",
            stacklevel=3,
        )
    if report.unlisted:
        warnings.warn(unlisted_message(report.unlisted), stacklevel=3)


# --------------------------------------------------------------------------- writing


def write_dataset(
    dataset: Dataset | Iterable[Episode], path: str | Path, *, overwrite: bool = False
) -> Path:
    """Write episodes in the public layout with the project's meta.csv schema.

    Every episode is checked before anything is written, so a bad one leaves no half-written
    folder. ``episode.meta["extra"]`` (arrays of length T) become extra data columns.

    :param dataset: the episodes; each needs all 18 channels in the dataset's order.
    :param path: the folder to create.
    :param overwrite: replace an existing dataset folder (one holding a meta.csv).
    :return: the folder.
    :raises ValueError: for an episode the loader would not read back as it is.
    :raises FileExistsError: when the folder exists, is not empty and ``overwrite`` is not set,
        or is not a dataset folder.
    """
    episodes = list(dataset)
    meta_cells = [_check_writable(e) for e in episodes]
    lower = Counter(e.id.lower() for e in episodes)
    clash = sorted(i for i, n in lower.items() if n > 1)
    if clash:
        raise ValueError(
            f"episode ids {clash} repeat (ignoring case): ids must be unique file names"
        )
    root = Path(path).expanduser()
    _prepare_folder(root, overwrite)
    (root / DATA_DIR).mkdir(parents=True)
    for episode in episodes:
        _write_data_file(root / DATA_DIR / f"{episode.id}.csv", episode)
    other_events = sorted({k for e in episodes for k in e.events if k not in EVENTS})
    header = ["id", "outcome", "source", "period", *PHASE_COLUMNS, *EVENTS]
    header += [EVENT_PREFIX + k for k in other_events] + [META_JSON_COLUMN]
    with open(root / META_FILE, "w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(header)
        for episode, meta_json in zip(episodes, meta_cells, strict=True):
            writer.writerow(_meta_cells(episode, other_events, meta_json))
    return root


def _check_writable(episode: Episode) -> str:
    """Refuse what the loader would not read back as it is; return the meta JSON cell."""
    name = episode.id
    if (
        not name or name != name.strip() or name.startswith(".") or name.lower().endswith(".csv")
        or re.search(r'[/\\\x00-\x1f,"]', name)
    ):  # fmt: skip
        raise ValueError(
            f"episode id {name!r} is not a plain file stem (no path separators, commas, quotes or .csv)"
        )
    if tuple(episode.channels) != CHANNELS:
        raise ValueError(
            f"episode {name}: has channels {list(episode.channels)}; the layout needs all of {list(CHANNELS)}"
        )
    if not (np.all(np.isfinite(episode.signals)) and np.all(np.isfinite(episode.time))):
        raise ValueError(f"episode {name}: signals and time must be finite to be written")
    if len(episode) == 0 or np.any(np.diff(episode.time) <= 0):
        raise ValueError(f"episode {name}: time must have samples and increase strictly")
    if episode.phases is not None and (
        np.any(np.diff(episode.phases) < 0) or not set(np.unique(episode.phases)) <= {0, 1, 2}
    ):
        raise ValueError(
            f"episode {name}: phases must run alignment, backspin, screwing in that order to be written"
        )
    if not all(math.isfinite(v) for v in episode.events.values()):
        raise ValueError(f"episode {name}: event times must be finite")
    extra = episode.meta.get("extra", {})
    for key, values in extra.items():
        if key.lower() in COLUMNS or np.shape(values) != (len(episode),):
            raise ValueError(
                f"episode {name}: extra column {key!r} must be a new name with {len(episode)} values"
            )
    meta = {k: v for k, v in episode.meta.items() if k != "extra"}
    try:
        return json.dumps(meta, default=_json_default) if meta else ""
    except (TypeError, ValueError) as error:
        raise ValueError(f"episode {name}: meta is not JSON-serialisable ({error})") from None


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} is not JSON-serialisable")


def _prepare_folder(root: Path, overwrite: bool) -> None:
    if not root.exists():
        return
    if not root.is_dir():
        raise FileExistsError(f"{root} exists and is not a folder")
    if not any(root.iterdir()):
        return
    if not overwrite:
        raise FileExistsError(
            f"{root} exists and is not empty: pass overwrite=True to replace the dataset there"
        )
    if not (root / META_FILE).is_file():
        raise FileExistsError(
            f"{root} is not a dataset folder (no {META_FILE}): refusing to overwrite it"
        )
    (root / META_FILE).unlink()
    shutil.rmtree(root / DATA_DIR, ignore_errors=True)


def _write_data_file(path: Path, episode: Episode) -> None:
    extra = episode.meta.get("extra", {})
    names = list(extra)
    columns = [episode.time.tolist(), *episode.signals.T.tolist()]
    fmt = "%r" + ",%.9g" * len(CHANNELS)
    for name in names:
        values = np.asarray(extra[name])
        numeric = values.dtype.kind in "fiub"
        if not numeric and any(re.search(r'[,"\n\r]', str(v)) for v in values):
            raise ValueError(
                f"episode {episode.id}: extra column {name!r} has text with commas, quotes or line ends"
            )
        columns.append(values.astype(np.float64).tolist() if numeric else [str(v) for v in values])
        fmt += ",%r" if numeric else ",%s"
    fmt += "\n"
    with open(path, "w", newline="", encoding="utf-8") as f:
        f.write(",".join([*COLUMNS, *names]) + "\n")
        f.write("".join(fmt % row for row in zip(*columns, strict=True)))


def _meta_cells(episode: Episode, other_events: list[str], meta_json: str) -> list[str]:
    def seconds(value: float | None) -> str:
        return "" if value is None else repr(float(value))

    starts: dict[int, float] = {}
    if episode.phases is not None:
        for code in range(len(PHASES)):
            where = np.flatnonzero(episode.phases == code)
            if where.size:
                starts[code] = float(episode.time[where[0]])
    cells = [episode.id, episode.outcome.value, episode.source, seconds(episode.period)]
    cells += [seconds(starts.get(code)) for code in range(len(PHASES))]
    cells += [seconds(episode.events.get(k)) for k in (*EVENTS, *other_events)]
    return cells + [meta_json]
