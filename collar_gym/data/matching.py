"""Matching meta.csv's rows to the files of ``data/``, and naming what does not match."""

from __future__ import annotations

import os
from collections import defaultdict
from pathlib import Path

from collar_gym.data.errors import DataError
from collar_gym.data.layout import DATA_DIR, file_key
from collar_gym.data.meta_csv import MetaRow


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
    loose = defaultdict(list)
    for name in files:
        loose[file_key(name)].append(name)
    used: dict[str, MetaRow] = {}  # file name -> the meta.csv row that took it
    for row in rows:
        if not row.id:
            continue
        name = f"{row.id}.csv"
        if name not in files and len(loose.get(file_key(name), [])) == 1:
            name = loose[file_key(name)][0]
        if name in used and used[name].id != row.id:  # one file for two ids, loaded once
            row.errors.append(DataError(
                f"episode {row.id!r} (line {row.line} of meta.csv) matches the data file "
                f"{DATA_DIR}/{name}, which line {used[name].line} ({used[name].id!r}) already "
                "takes: ids that differ only in case or Unicode form name one file",
                files[name],
            ))  # fmt: skip
        elif name in files and files[name].is_file():
            row.file = files[name]
            used.setdefault(name, row)
        elif name in files:  # there, but no readable file: say what is in its place, once
            used.setdefault(name, row)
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
