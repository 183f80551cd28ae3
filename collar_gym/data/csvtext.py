"""Reading CSV text the way both files of the layout need it: encoding, line ends, delimiter, numbers."""

from __future__ import annotations

from pathlib import Path

from collar_gym.data.errors import DataError

_OTHER_DELIMITERS = ((";", "semicolons (';')"), ("\t", "tabs"), ("|", "bars ('|')"))


def delimiter_problem(header: str, path: Path) -> DataError | None:
    """A header without commas but with another separator: the file uses another delimiter."""
    if "," in header:
        return None
    for delimiter, name in _OTHER_DELIMITERS:
        if delimiter in header:
            return DataError(f"fields are separated by {name}: expected commas (',')", path, row=1)
    return None


def read_text(path: Path) -> str:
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


def parse_number(cell: str) -> float | None:
    """The cell as a float, or None when it is not a number (what numpy's parser accepts)."""
    if "_" in cell:
        return None
    try:
        return float(cell)
    except ValueError:
        return None
