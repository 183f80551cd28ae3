"""A binary cache of loaded datasets, so a second load does not parse CSV again.

An entry lives in ``cache_dir()/datasets/<folder key>-<content key>/``:

- ``signals.npy``: every episode's float32 signals, concatenated (sum of T, 18);
- ``time.npy`` (float64) and ``phases.npy`` (int8, -1 where an episode has none), aligned with it;
- ``extra.npz``: the extra columns kept with ``extra_columns="keep"``, if any;
- ``index.json``: per episode its offset, length, outcome, period, events, source and meta,
  and the load report.

The ``.npy`` files are memory-mapped read-only: episodes are views into them, so processes
loading the same folder share one copy in the page cache. The content key hashes the
folder's resolved path, the load options, meta.csv's bytes, and the name, size and
modification time of every entry of ``data/``: changing, adding or removing a data file
makes a new entry (and the folder's older entries are removed). An entry is written to a
temporary folder and renamed into place, so concurrent loads never see half an entry.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from collar_gym.data.channels import CHANNELS
from collar_gym.data.dataset import Dataset
from collar_gym.data.episode import Episode
from collar_gym.data.io import DATA_DIR, META_FILE, LoadReport, read_only
from collar_gym.paths import cache_dir

#: Bump when the entry format or the loader's output changes: older entries are then ignored.
CACHE_VERSION = 1


class DatasetCache:
    """The cache entry of one dataset folder loaded with some options.

    :param root: the dataset folder.
    :param options: the load options that change the result (they are part of the key).
    """

    def __init__(self, root: Path, options: dict[str, Any]) -> None:
        self.root = root
        ident = json.dumps(
            {"version": CACHE_VERSION, "root": str(root.resolve()), "options": options},
            sort_keys=True,
        )
        self.prefix = hashlib.sha256(ident.encode()).hexdigest()[:16]
        content = _content_key(root)
        self.folder = (
            None if content is None else cache_dir() / "datasets" / f"{self.prefix}-{content}"
        )

    def load(self) -> Dataset | None:
        """The cached dataset, or None when there is no valid entry."""
        if self.folder is None or not (self.folder / "index.json").is_file():
            return None
        try:
            return _read_entry(self.folder, self.root)
        except (OSError, ValueError, KeyError) as error:
            warnings.warn(f"ignoring a broken cache entry {self.folder}: {error}", stacklevel=3)
            return None

    def store(self, dataset: Dataset) -> Dataset:
        """Write the entry and return the dataset read back from it (memory-mapped).

        When the cache cannot be written (disk full, read-only), warns and returns the
        dataset as it is, read-only.
        """
        if self.folder is None:
            return read_only(dataset)
        tmp = self.folder.with_name(f"{self.folder.name}.tmp-{os.getpid()}")
        try:
            shutil.rmtree(tmp, ignore_errors=True)
            _write_entry(tmp, dataset)
            try:
                tmp.rename(self.folder)
            except OSError:  # another process stored the same entry first
                shutil.rmtree(tmp, ignore_errors=True)
            self._remove_stale()
            return _read_entry(self.folder, self.root)
        except OSError as error:
            shutil.rmtree(tmp, ignore_errors=True)
            warnings.warn(
                f"could not write the dataset cache in {self.folder.parent}: {error}", stacklevel=3
            )
            return read_only(dataset)

    def _remove_stale(self) -> None:
        """Drop this folder's entries for older contents (a mapped file stays readable on POSIX)."""
        for entry in self.folder.parent.glob(f"{self.prefix}-*"):
            if entry != self.folder and ".tmp-" not in entry.name:
                shutil.rmtree(entry, ignore_errors=True)


def _content_key(root: Path) -> str | None:
    """A hash of meta.csv's bytes and of data/'s names, sizes and mtimes; None if unreadable."""
    digest = hashlib.sha256()
    try:
        digest.update((root / META_FILE).read_bytes())
        with os.scandir(root / DATA_DIR) as entries:
            for entry in sorted(entries, key=lambda e: e.name):
                stat = entry.stat()
                digest.update(f"{entry.name}\0{stat.st_size}\0{stat.st_mtime_ns}\n".encode())
    except OSError:
        return None  # the loader reports the missing file or folder
    return digest.hexdigest()[:32]


def _write_entry(folder: Path, dataset: Dataset) -> None:
    folder.mkdir(parents=True)
    total = sum(len(e) for e in dataset)
    signals = np.lib.format.open_memmap(
        folder / "signals.npy", "w+", np.float32, (total, len(CHANNELS))
    )
    time = np.lib.format.open_memmap(folder / "time.npy", "w+", np.float64, (total,))
    phases = np.lib.format.open_memmap(folder / "phases.npy", "w+", np.int8, (total,))
    index, extra, offset = [], {}, 0
    for i, e in enumerate(dataset):
        n = len(e)
        signals[offset : offset + n] = e.signals
        time[offset : offset + n] = e.time
        phases[offset : offset + n] = -1 if e.phases is None else e.phases
        meta = {k: v for k, v in e.meta.items() if k != "extra"}
        for j, values in enumerate(e.meta.get("extra", {}).values()):
            extra[f"{i}_{j}"] = values
        index.append({
            "id": e.id, "outcome": e.outcome.value, "offset": offset, "length": n, "period": e.period,
            "phases": e.phases is not None, "events": e.events, "source": e.source, "meta": meta,
            "extra": list(e.meta.get("extra", {})),
        })  # fmt: skip
        offset += n
    for array in (signals, time, phases):
        array.flush()
    del signals, time, phases
    if extra:
        np.savez(folder / "extra.npz", **extra)
    report = dataset.report or LoadReport()
    entry = {
        "version": CACHE_VERSION, "episodes": index,
        "report": {"skipped": report.skipped, "unlisted": report.unlisted, "warnings": report.warnings},
    }  # fmt: skip
    (folder / "index.json").write_text(json.dumps(entry))


def _read_entry(folder: Path, root: Path) -> Dataset:
    entry = json.loads((folder / "index.json").read_text())
    if entry["version"] != CACHE_VERSION:
        raise ValueError(f"cache version {entry['version']}, expected {CACHE_VERSION}")
    signals, time, phases = (_map(folder / f"{n}.npy") for n in ("signals", "time", "phases"))
    extra = {}
    if (folder / "extra.npz").is_file():
        with np.load(folder / "extra.npz") as saved:
            extra = {k: saved[k] for k in saved.files}
    episodes = []
    for i, item in enumerate(entry["episodes"]):
        part = slice(item["offset"], item["offset"] + item["length"])
        meta = dict(item["meta"])
        if item["extra"]:
            meta["extra"] = {name: extra[f"{i}_{j}"] for j, name in enumerate(item["extra"])}
        episodes.append(Episode(
            id=item["id"], outcome=item["outcome"], signals=signals[part], time=time[part],
            channels=CHANNELS, period=item["period"], phases=phases[part] if item["phases"] else None,
            events=item["events"], source=item["source"], meta=meta,
        ))  # fmt: skip
    report = entry["report"]
    return Dataset(
        episodes, root=str(root),
        report=LoadReport([tuple(s) for s in report["skipped"]], report["unlisted"], report["warnings"]),
    )  # fmt: skip


def _map(path: Path) -> np.ndarray:
    """A read-only view of a .npy file: memory-mapped, as a plain ndarray (not np.memmap)."""
    try:
        array = np.asarray(np.load(path, mmap_mode="r"))
    except ValueError:  # an empty array cannot be mapped
        array = np.load(path)
    array.flags.writeable = False
    return array
