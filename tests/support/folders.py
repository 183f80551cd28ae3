"""Hand-written dataset folders: meta.csv and data file texts, and a folder with known problems."""

from __future__ import annotations

from pathlib import Path

from collar_gym.data import COLUMNS

HEADER = ",".join(COLUMNS)


def rows_text(n: int = 5, first: int = 0, t0: float = 0.0) -> str:
    """Data rows first..first+n-1 of the 19 columns: time t0 + 12 ms per row, cell j of row i is i + j/10."""
    return "".join(
        ",".join([repr(t0 + i * 0.012)] + [f"{i + j / 10:g}" for j in range(1, 19)]) + "\n"
        for i in range(first, first + n)
    )


def make_folder(root: Path, meta: str, files: dict[str, str]) -> Path:
    """A dataset folder from hand-written meta.csv text and data file texts."""
    (root / "data").mkdir(parents=True)
    (root / "meta.csv").write_text(meta)
    for name, text in files.items():
        (root / "data" / name).write_text(text)
    return root


def broken_folder(root):
    """Seven listed episodes with six different problems, and an unlisted file."""
    lines = (HEADER + "\n" + rows_text()).splitlines()
    nan = lines[:3] + [lines[3].replace(",3,", ",nan,")] + lines[4:]
    text = lines[:2] + [lines[2].replace(",1.1,", ",oops,")] + lines[3:]
    backwards = lines[:5] + ["0.0" + lines[5][lines[5].index(",") :]]
    files = {
        "good.csv": "\n".join(lines) + "\n",
        "nan.csv": "\n".join(nan) + "\n",
        "text.csv": "\n".join(text) + "\n",
        "backwards.csv": "\n".join(backwards) + "\n",
        "header_only.csv": HEADER + "\n",
        "semicolons.csv": "\n".join(lines).replace(",", ";") + "\n",
        "stray.csv": "\n".join(lines) + "\n",
    }
    meta = "id,outcome\ngood,mounted\nnan,jammed\ntext,mounted\nbackwards,mounted\nheader_only,jammed\n"
    meta += "semicolons,mounted\nmissing,mounted\nodd,exploded\ngood,jammed\n"
    files["odd.csv"] = files["good.csv"]
    return make_folder(root, meta, files)


EXPECTED = [
    ("meta.csv", 2, "id", "duplicate id 'good': listed on lines 2, 10"),
    ("data/nan.csv", 4, "mx", "NaN is not allowed"),
    ("data/text.csv", 3, "x", "'oops' is not a number"),
    ("data/backwards.csv", 6, "time", "time 0.0 does not increase from 0.036"),
    ("data/header_only.csv", 1, None, "header but no data rows"),
    ("data/semicolons.csv", 1, None, "separated by semicolons"),
    ("data/missing.csv", None, None, "its data file data/missing.csv does not exist"),
    ("meta.csv", 9, "outcome", "unknown label 'exploded'"),
    ("meta.csv", 10, "id", "duplicate id 'good'"),
]
