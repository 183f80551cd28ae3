"""Writing episodes in the public layout with the project's meta.csv schema (:func:`write_dataset`).

Data files are written with ``repr`` for time (float64, exact) and ``%.9g`` for the
float32 signals, which reads back bit for bit.
"""

from __future__ import annotations

import csv
import json
import math
import re
import shutil
from collections import Counter
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from collar_gym.data.channels import CHANNELS, COLUMNS
from collar_gym.data.dataset import Dataset
from collar_gym.data.episode import EVENTS, PHASES, Episode
from collar_gym.data.layout import (
    DATA_DIR,
    EVENT_PREFIX,
    EXTRA_META_KEY,
    META_FILE,
    META_JSON_COLUMN,
    PHASE_COLUMNS,
    file_key,
)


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
    # as the loader matches files (file_key): on a case-insensitive or normalising file
    # system (macOS, Windows) such ids would write one file, the last over the others
    keys = Counter(file_key(e.id) for e in episodes)
    clash = sorted(e.id for e in episodes if keys[file_key(e.id)] > 1)
    if clash:
        raise ValueError(
            f"episode ids {clash} repeat (ignoring case and Unicode form): ids must be "
            "unique file names"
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
    for event in episode.events:
        if not _reads_back_as_name(event):
            raise ValueError(f"episode {name}: event {event!r} {_NAME_RULE}")
    extra = episode.meta.get(EXTRA_META_KEY, {})
    if not isinstance(extra, dict):
        raise ValueError(
            f"episode {name}: meta[{EXTRA_META_KEY!r}] is {type(extra).__name__}: expected a dict of extra "
            "data columns (name -> array of one value per sample)"
        )
    for key, values in extra.items():
        if not isinstance(key, str) or not _reads_back_as_name(key) or key in COLUMNS:
            raise ValueError(
                f"episode {name}: extra column {key!r} {_NAME_RULE}, and not one of the "
                f"{len(COLUMNS)} columns of the layout"
            )
        if np.shape(values) != (len(episode),):
            raise ValueError(
                f"episode {name}: extra column {key!r} has shape {np.shape(values)}: "
                f"expected {len(episode)} values, one per sample"
            )
        values = np.asarray(values)
        if values.dtype.kind not in "fiub" and not all(_reads_back_as_text(str(v)) for v in values):
            raise ValueError(
                f"episode {name}: extra column {key!r} has text with commas, quotes, line ends "
                "or surrounding spaces"
            )
    meta = {k: v for k, v in episode.meta.items() if k != EXTRA_META_KEY}
    try:
        return json.dumps(meta, default=_json_default) if meta else ""
    except (TypeError, ValueError) as error:
        raise ValueError(f"episode {name}: meta is not JSON-serialisable ({error})") from None


_NAME_RULE = "must be a lower-case name without commas, quotes, line ends or surrounding spaces"


def _reads_back_as_name(name: str) -> bool:
    """Whether a column or event name comes back from the loader's header as it is."""
    loaded = name.strip().strip("\"'").strip().lower()
    return bool(name) and name == loaded and _reads_back_as_text(name)


def _reads_back_as_text(cell: str) -> bool:
    return cell == cell.strip() and not re.search(r'[,"\n\r]', cell)


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} is not JSON-serialisable")


def check_writable_folder(
    root: str | Path, overwrite: bool, option: str = "overwrite=True"
) -> bool:
    """Whether :func:`write_dataset` may write into ``root``, touching nothing.

    :param option: how the caller names the overwrite switch, for the message.
    :return: True when there is a dataset to replace.
    :raises FileExistsError: ``root`` is a file, or a folder that is not empty and either
        ``overwrite`` is off or it holds no dataset (no meta.csv).
    """
    root = Path(root).expanduser()
    if not root.exists():
        return False
    if not root.is_dir():
        raise FileExistsError(f"{root} exists and is not a folder")
    if not any(root.iterdir()):
        return False
    if not overwrite:
        raise FileExistsError(
            f"{root} exists and is not empty: pass {option} to replace the dataset there"
        )
    if not (root / META_FILE).is_file():
        raise FileExistsError(
            f"{root} is not a dataset folder (no {META_FILE}): refusing to overwrite it"
        )
    return True


def _prepare_folder(root: Path, overwrite: bool) -> None:
    if not check_writable_folder(root, overwrite):
        return
    (root / META_FILE).unlink()
    shutil.rmtree(root / DATA_DIR, ignore_errors=True)


def _write_data_file(path: Path, episode: Episode) -> None:
    extra = episode.meta.get(EXTRA_META_KEY, {})
    names = list(extra)
    columns = [episode.time.tolist(), *episode.signals.T.tolist()]
    fmt = "%r" + ",%.9g" * len(CHANNELS)
    for name in names:
        values = np.asarray(extra[name])
        numeric = values.dtype.kind in "fiub"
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
