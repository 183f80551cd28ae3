"""A binary cache of loaded datasets, so a second load does not parse CSV again.

An entry lives in ``cache_dir()/datasets/<folder key>-<content key>/``:

- ``signals.npy``: every episode's float32 signals, concatenated (sum of T, 18);
- ``time.npy`` (float64) and ``phases.npy`` (int8, -1 where an episode has none), aligned with it;
- ``extra.npz``: the extra columns kept with ``extra_columns="keep"``, if any;
- ``index.json``: per episode its offset, length, outcome, period, events, source, meta and
  the CRC-32 of its rows, the load report, and a CRC-32 of all of that.

The ``.npy`` files are memory-mapped read-only: episodes are views into them, so processes
loading the same folder share one copy in the page cache. An entry is written to a
temporary folder and renamed into place, so concurrent loads never see half an entry; the
temporary folder of a process killed while writing is removed by the next store of the folder.

**Integrity.** Every load checks an entry cheaply: the index's own checksum, the ``.npy``
headers (dtype, shape) against the index, each file's size against its header, and that
the episodes' offsets tile the arrays. The first load of an entry in a process also checks
every episode's CRC-32 (about 0.1 s for the 479 episodes of the public dataset's size,
measured by ``benchmarks/bench_load.py``); ``collar-screw data validate --cache`` checks
them on demand. A broken entry (truncated or garbled file, a file deleted, bytes changed)
is rebuilt from the CSV files with one warning line.

**The key.** The content key hashes the folder's resolved path, the load options,
meta.csv's bytes, and, by default (``cache_key="stat"``), the name, size and modification
time of every entry of ``data/``: changing, adding or removing a data file makes a new
entry (and the folder's older entries are removed). A data file edited in place that keeps
its size and modification time (a tool that restores the mtime, a byte changed and
``touch -r``) is **not** seen, and the old entry is served. ``cache_key="content"`` (or
``COLLAR_GYM_CACHE_KEY=content``) hashes every data file's bytes instead: such edits are
seen, at the cost of reading every file on each load.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import warnings
import zlib
from pathlib import Path
from typing import Any, Literal

import numpy as np

from collar_gym.data.channels import CHANNELS
from collar_gym.data.dataset import Dataset, LoadReport, read_only
from collar_gym.data.episode import Episode
from collar_gym.data.layout import DATA_DIR, EXTRA_META_KEY, META_FILE
from collar_gym.paths import cache_dir

#: Bump when the entry format or the loader's output changes: older entries are then ignored.
CACHE_VERSION = 5
#: Environment variable choosing the default cache key: ``stat`` or ``content``.
CACHE_KEY_ENV = "COLLAR_GYM_CACHE_KEY"
CacheKey = Literal["stat", "content"]
CACHE_KEYS: tuple[str, ...] = ("stat", "content")

#: The ``.npy`` files of an entry with their dtype and number of columns (None: 1-D).
_ARRAYS: dict[str, tuple[type, int | None]] = {
    "signals": (np.float32, len(CHANNELS)),
    "time": (np.float64, None),
    "phases": (np.int8, None),
}
#: Entries whose checksums this process has verified, with the stat of their files then.
_verified: dict[Path, tuple] = {}


def forget_checks() -> None:
    """Forget which entries this process verified: the next load checks every checksum again."""
    _verified.clear()


class BrokenEntry(ValueError):
    """A cache entry that fails its checks; the reason names the file."""


def resolve_cache_key(cache_key: str | None) -> CacheKey:
    """``cache_key``, or ``$COLLAR_GYM_CACHE_KEY`` when None, else ``"stat"``; checked."""
    key = cache_key if cache_key is not None else os.environ.get(CACHE_KEY_ENV) or "stat"
    if key not in CACHE_KEYS:
        origin = "cache_key" if cache_key is not None else f"${CACHE_KEY_ENV}"
        raise ValueError(f"{origin}={key!r}: expected 'stat' or 'content'")
    return key  # type: ignore[return-value]


class DatasetCache:
    """The cache entry of one dataset folder loaded with some options.

    :param root: the dataset folder.
    :param options: the load options that change the result (they are part of the key).
    :param cache_key: ``"stat"`` (names, sizes and mtimes of the data files) or
        ``"content"`` (their bytes); None: :func:`resolve_cache_key`.
    """

    def __init__(
        self, root: Path, options: dict[str, Any], cache_key: CacheKey | None = None
    ) -> None:
        self.root = root
        self.cache_key = resolve_cache_key(cache_key)
        ident = {"version": CACHE_VERSION, "root": str(root.resolve()), "options": options}
        if self.cache_key != "stat":
            # its own entries: loads alternating the two keys would each remove the other's
            # entry as stale and parse the CSV files again (stat entries keep their names)
            ident["cache_key"] = self.cache_key
        self.prefix = hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:16]
        content = _content_key(root, self.cache_key)
        self.folder = (
            None if content is None else cache_dir() / "datasets" / f"{self.prefix}-{content}"
        )

    def load(self) -> Dataset | None:
        """The cached dataset, or None when there is no valid entry (a broken one is warned about)."""
        if self.folder is None or not self.folder.exists():
            return None
        try:
            return _read_entry(self.folder, self.root)
        except BrokenEntry as error:
            warnings.warn(
                f"broken dataset cache entry, rebuilding it from the CSV files: {error}",
                stacklevel=3,
            )
            return None

    def store(self, dataset: Dataset) -> Dataset:
        """Write the entry and return the dataset read back from it (memory-mapped).

        A broken entry in its place is replaced; a valid one (another process stored it
        first) is used as it is. When the cache cannot be written (disk full, read-only),
        warns and returns the dataset as it is, read-only.
        """
        if self.folder is None:
            return read_only(dataset)
        tmp = self.folder.with_name(f"{self.folder.name}.tmp-{os.getpid()}")
        try:
            shutil.rmtree(tmp, ignore_errors=True)
            _write_entry(tmp, dataset)
            if not _place(tmp, self.folder, self.root):
                shutil.rmtree(tmp, ignore_errors=True)
            self._remove_stale()
            return _read_entry(self.folder, self.root)
        except (OSError, BrokenEntry) as error:
            shutil.rmtree(tmp, ignore_errors=True)
            warnings.warn(
                f"could not write the dataset cache in {self.folder.parent}: {error}", stacklevel=3
            )
            return read_only(dataset)

    def verify(self) -> str | None:
        """Check the entry completely, every checksum included.

        :return: None when it is valid, else the reason (naming the file); also when
            there is no entry for the folder's current content.
        """
        if self.folder is None or not self.folder.is_dir():
            return f"no cache entry for the current content of {self.root}"
        try:
            _read_entry(self.folder, self.root, deep=True)
        except BrokenEntry as error:
            return str(error)
        return None

    def differs_from(self, fresh: Dataset) -> str | None:
        """How the entry differs from ``fresh``, the folder parsed anew, or None when it holds
        the same episodes (a ``stat`` key cannot see an edit that keeps sizes and mtimes).

        :raises BrokenEntry: for an entry that cannot be read.
        """
        cached = _read_entry(self.folder, self.root)
        if cached.ids != fresh.ids:
            return f"it holds {len(cached)} episodes, the CSV files {len(fresh)} (or other ids)"
        for old, new in zip(cached, fresh, strict=True):
            for name in ("outcome", "period", "events", "source", "channels"):
                if getattr(old, name) != getattr(new, name):
                    return f"episode {old.id!r}: its {name} differs from the CSV files'"
            for name in ("signals", "time", "phases"):
                a, b = getattr(old, name), getattr(new, name)
                if (a is None) != (b is None) or (a is not None and not np.array_equal(a, b)):
                    return f"episode {old.id!r}: its {name} differ from the CSV files'"
            if not _same_meta(old.meta, new.meta):
                return f"episode {old.id!r}: its metadata differ from the CSV files'"
        return None

    def _remove_stale(self) -> None:
        """Drop this folder's entries for older contents (a mapped file stays readable on POSIX)
        and the temporary folders of processes that died writing one (killed mid-store)."""
        for entry in self.folder.parent.glob(f"{self.prefix}-*"):
            if entry == self.folder:
                continue
            if ".tmp-" in entry.name:  # <entry>.tmp-<pid> or <entry>.tmp-broken-<pid>
                pid = entry.name.rpartition("-")[2]
                if not pid.isdigit() or _alive(int(pid)):
                    continue
            shutil.rmtree(entry, ignore_errors=True)


def _alive(pid: int) -> bool:
    """Whether a process ``pid`` runs (one of another user's counts)."""
    try:
        os.kill(pid, 0)
    except (ProcessLookupError, OverflowError):  # none, or beyond any pid
        return False
    except PermissionError:  # another user's
        return True
    return True


def _same_meta(a: dict[str, Any], b: dict[str, Any]) -> bool:
    if a.keys() != b.keys():
        return False
    for key, value in a.items():
        other = b[key]
        if isinstance(value, dict) and isinstance(other, dict):
            if not _same_meta(value, other):
                return False
        elif isinstance(value, np.ndarray) or isinstance(other, np.ndarray):
            if not np.array_equal(np.asarray(value), np.asarray(other)):
                return False
        elif value != other:
            return False
    return True


def _place(tmp: Path, folder: Path, root: Path) -> bool:
    """Rename ``tmp`` to ``folder``, replacing a broken entry there; False: a valid one stays."""
    try:
        tmp.rename(folder)
        return True
    except OSError:
        pass
    try:  # another process stored the same entry first, or a broken one is in the way
        _read_entry(folder, root, deep=True)
        return False
    except BrokenEntry:
        pass
    aside = folder.with_name(f"{folder.name}.tmp-broken-{os.getpid()}")
    try:
        folder.rename(aside)  # atomically out of the way: readers never see a mix
    except OSError:
        pass  # another process moved it first
    shutil.rmtree(aside, ignore_errors=True)
    try:
        tmp.rename(folder)
        return True
    except OSError:  # another process placed its own (valid) entry meanwhile
        return False


def _content_key(root: Path, cache_key: CacheKey) -> str | None:
    """A hash of meta.csv's bytes and of data/'s names with sizes and mtimes, or bytes; None if unreadable."""
    digest = hashlib.sha256(cache_key.encode())
    try:
        digest.update((root / META_FILE).read_bytes())
        with os.scandir(root / DATA_DIR) as entries:
            for entry in sorted(entries, key=lambda e: e.name):
                if cache_key == "content":
                    content = hashlib.blake2b()
                    if entry.is_file():
                        with open(entry.path, "rb") as f:
                            while chunk := f.read(1 << 20):
                                content.update(chunk)
                    digest.update(f"{entry.name}\0{content.hexdigest()}\n".encode())
                else:
                    stat = entry.stat()
                    digest.update(f"{entry.name}\0{stat.st_size}\0{stat.st_mtime_ns}\n".encode())
    except OSError:
        return None  # the loader reports the missing file or folder
    return digest.hexdigest()[:32]


def _crc(*arrays: np.ndarray) -> int:
    crc = 0
    for array in arrays:
        crc = zlib.crc32(np.ascontiguousarray(array).data, crc)
    return crc


def _index_crc(entry: dict[str, Any]) -> int:
    body = {k: v for k, v in entry.items() if k != "crc32"}
    return zlib.crc32(json.dumps(body, sort_keys=True).encode())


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
        part = slice(offset, offset + n)
        signals[part] = e.signals
        time[part] = e.time
        phases[part] = -1 if e.phases is None else e.phases
        meta = {k: v for k, v in e.meta.items() if k != EXTRA_META_KEY}
        for j, values in enumerate(e.meta.get(EXTRA_META_KEY, {}).values()):
            extra[f"{i}_{j}"] = values
        index.append({
            "id": e.id, "outcome": e.outcome.value, "offset": offset, "length": n, "period": e.period,
            "phases": e.phases is not None, "events": e.events, "source": e.source, "meta": meta,
            "extra": list(e.meta.get(EXTRA_META_KEY, {})),
            "crc32": _crc(signals[part], time[part], phases[part]),
        })  # fmt: skip
        offset += n
    for array in (signals, time, phases):
        array.flush()
    del signals, time, phases
    if extra:
        np.savez(folder / "extra.npz", **extra)
    report = dataset.report or LoadReport()
    entry = {
        "version": CACHE_VERSION, "episodes": index, "rows": total, "extra": bool(extra),
        "report": {"skipped": report.skipped, "unlisted": report.unlisted, "warnings": report.warnings},
    }  # fmt: skip
    # tuples of the report become lists in JSON: checksum what is read back
    entry = json.loads(json.dumps(entry))
    entry["crc32"] = _index_crc(entry)
    (folder / "index.json").write_text(json.dumps(entry))


def _read_entry(folder: Path, root: Path, deep: bool = False) -> Dataset:
    """The dataset of an entry, checked; the checksums on first use in this process or when ``deep``.

    :raises BrokenEntry: naming the file that fails a check.
    """
    try:
        return _checked_entry(folder, root, deep)
    except BrokenEntry:
        raise
    except Exception as error:  # noqa: BLE001 - any failure to read a cache entry means rebuild it
        raise BrokenEntry(f"{folder}: unreadable ({type(error).__name__}: {error})") from None


def _checked_entry(folder: Path, root: Path, deep: bool) -> Dataset:
    index_path = folder / "index.json"
    try:
        entry = json.loads(index_path.read_text())
    except (OSError, ValueError) as error:
        raise BrokenEntry(f"{index_path}: {error}") from None
    if not isinstance(entry, dict) or entry.get("version") != CACHE_VERSION:
        version = entry.get("version") if isinstance(entry, dict) else None
        raise BrokenEntry(f"{index_path}: cache version {version!r}, expected {CACHE_VERSION}")
    if entry.get("crc32") != _index_crc(entry):
        raise BrokenEntry(f"{index_path}: its checksum does not match its content")
    total = entry["rows"]
    arrays = {name: _map(folder / f"{name}.npy", total, *spec) for name, spec in _ARRAYS.items()}
    items = entry["episodes"]
    offset = 0
    for item in items:
        if item["offset"] != offset or item["length"] < 0:
            raise BrokenEntry(
                f"{index_path}: episode {item['id']} has offset {item['offset']}, expected {offset}"
            )
        offset += item["length"]
    if offset != total:
        raise BrokenEntry(f"{index_path}: the episodes hold {offset} rows, the arrays {total}")
    signals, time, phases = arrays["signals"], arrays["time"], arrays["phases"]
    stamp = tuple(_stamp(folder / f"{n}.npy") for n in _ARRAYS)
    check = deep or _verified.get(folder) != stamp
    extra = {}
    if entry["extra"]:
        with np.load(folder / "extra.npz") as saved:
            extra = {k: saved[k] for k in saved.files}
    episodes = []
    for i, item in enumerate(items):
        part = slice(item["offset"], item["offset"] + item["length"])
        if check and _crc(signals[part], time[part], phases[part]) != item["crc32"]:
            raise BrokenEntry(
                f"{folder}: the rows of episode {item['id']} do not match their checksum "
                "(signals.npy, time.npy or phases.npy changed)"
            )
        meta = dict(item["meta"])
        if item["extra"]:
            meta[EXTRA_META_KEY] = {name: extra[f"{i}_{j}"] for j, name in enumerate(item["extra"])}
        episodes.append(Episode(
            id=item["id"], outcome=item["outcome"], signals=signals[part], time=time[part],
            channels=CHANNELS, period=item["period"], phases=phases[part] if item["phases"] else None,
            events=item["events"], source=item["source"], meta=meta,
        ))  # fmt: skip
    if check:
        _verified[folder] = stamp
    report = entry["report"]
    return Dataset(
        episodes, root=str(root),
        report=LoadReport([tuple(s) for s in report["skipped"]], report["unlisted"], report["warnings"]),
    )  # fmt: skip


def _stamp(path: Path) -> tuple[int, int, int]:
    stat = path.stat()
    return stat.st_ino, stat.st_size, stat.st_mtime_ns


def _map(path: Path, rows: int, dtype: type, columns: int | None) -> np.ndarray:
    """A read-only view of a .npy file, checked against the shape and dtype expected.

    Memory-mapped, as a plain ndarray (not np.memmap); an empty array is read (it cannot be mapped).

    :raises BrokenEntry: naming the file when it is missing, truncated, longer, or of another shape.
    """
    shape = (rows,) if columns is None else (rows, columns)
    try:
        with open(path, "rb") as f:
            version = np.lib.format.read_magic(f)
            read = {(1, 0): np.lib.format.read_array_header_1_0}.get(
                version, np.lib.format.read_array_header_2_0
            )
            header = read(f)  # (shape, fortran order, dtype)
            data_offset = f.tell()
    except FileNotFoundError:
        raise BrokenEntry(f"{path}: missing") from None
    except Exception as error:  # noqa: BLE001 - a garbled header fails in many ways
        raise BrokenEntry(f"{path}: unreadable header ({type(error).__name__}: {error})") from None
    found_shape, fortran, found_dtype = header
    if found_shape != shape or fortran or found_dtype != np.dtype(dtype):
        raise BrokenEntry(
            f"{path}: holds {found_dtype} {found_shape}, expected {np.dtype(dtype)} {shape}"
        )
    size = path.stat().st_size
    expected = data_offset + int(np.prod(shape)) * np.dtype(dtype).itemsize
    if size != expected:
        raise BrokenEntry(f"{path}: {size} bytes, expected {expected}")
    if rows == 0:
        array = np.zeros(shape, dtype)
    else:
        array = np.asarray(np.memmap(path, dtype, "r", data_offset, shape))
    array.flags.writeable = False
    return array
