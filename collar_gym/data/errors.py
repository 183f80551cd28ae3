"""The error raised for data that does not match the dataset's layout."""

from __future__ import annotations

from pathlib import Path


class DataError(ValueError):
    """Bad input data, with the place it was found and what was expected there.

    :param message: what is wrong and what was expected.
    :param path: the file (or folder) concerned.
    :param row: the 1-based line number in that file, header included, when one applies.
    :param column: the column concerned, when one applies.
    """

    def __init__(
        self,
        message: str,
        path: str | Path | None = None,
        row: int | None = None,
        column: str | None = None,
    ) -> None:
        self.path = None if path is None else Path(path)
        self.row = row
        self.column = column
        self.reason = message
        where = []
        if self.path is not None:
            where.append(str(self.path))
        if row is not None:
            where.append(f"line {row}")
        if column is not None:
            where.append(f"column {column!r}")
        super().__init__(f"{', '.join(where)}: {message}" if where else message)
