"""Loading a dataset folder (:func:`load_dataset`): meta.csv, data files, matching, the cache."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Literal

import numpy as np

from collar_gym.data.cache import DatasetCache
from collar_gym.data.channels import CHANNELS
from collar_gym.data.dataset import Dataset, LoadReport, read_only
from collar_gym.data.episode import Episode
from collar_gym.data.episode_file import EpisodeTable, read_episode_file
from collar_gym.data.layout import EXTRA_META_KEY, META_FILE, ExtraColumns, OnError
from collar_gym.data.matching import list_data_files, match_files, unlisted_message
from collar_gym.data.meta_csv import MetaRow, event_warnings, phase_problems, read_meta
from collar_gym.data.value_checks import DatasetRemarks

#: load_dataset's defaults, shared with :func:`dataset_cache_entry` so both name one entry.
DEFAULT_ON_ERROR: OnError = "raise"
DEFAULT_EXTRA_COLUMNS: ExtraColumns = "ignore"


def load_dataset(
    path: str | Path,
    *,
    on_error: OnError = DEFAULT_ON_ERROR,
    cache: bool = True,
    extra_columns: ExtraColumns = DEFAULT_EXTRA_COLUMNS,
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
    root = Path(path).expanduser()
    store = _cache(root, on_error, extra_columns, cache_key) if cache else None
    dataset = store.load() if store is not None else None
    if dataset is None:
        dataset = parse_dataset(root, on_error, extra_columns)
        dataset = store.store(dataset) if store is not None else read_only(dataset)
    _warn(dataset.report)
    return dataset


def dataset_cache_entry(
    path: str | Path,
    *,
    on_error: OnError = DEFAULT_ON_ERROR,
    extra_columns: ExtraColumns = DEFAULT_EXTRA_COLUMNS,
    cache_key: Literal["stat", "content"] | None = None,
) -> Path | None:
    """The cache entry folder that :func:`load_dataset` with the same arguments reads or writes.

    For files kept beside a folder's entry (the environment's replay table), so they follow
    the same key. The folder may not exist (not loaded yet, or since changed).

    :return: the entry's folder, or None when the folder's content cannot be keyed (no meta.csv
        or data/).
    """
    return _cache(Path(path).expanduser(), on_error, extra_columns, cache_key).folder


def _cache(
    root: Path, on_error: OnError, extra_columns: ExtraColumns, cache_key: str | None
) -> DatasetCache:
    """The cache entry of ``root`` loaded with these options (checked)."""
    if on_error not in ("raise", "skip"):
        raise ValueError(f"on_error={on_error!r}: expected 'raise' or 'skip'")
    if extra_columns not in ("ignore", "keep"):
        raise ValueError(f"extra_columns={extra_columns!r}: expected 'ignore' or 'keep'")
    return DatasetCache(root, {"on_error": on_error, "extra_columns": extra_columns}, cache_key)


def parse_dataset(root: Path, on_error: OnError, extra_columns: ExtraColumns) -> Dataset:
    """The dataset parsed from its CSV files, the cache left alone (:func:`load_dataset`'s options)."""
    rows = read_meta(root)
    report = LoadReport(unlisted=match_files(rows, list_data_files(root), root))
    episodes, remarks = [], DatasetRemarks()
    for row in rows:
        errors = row.errors
        check = None
        if not errors:
            check = read_episode_file(row.file, extra_columns)
            errors = check.errors or phase_problems(row, check.table.time, root / META_FILE)
        if errors:
            if on_error == "raise":
                raise errors[0]
            more = f" (and {len(errors) - 1} more problems)" if len(errors) > 1 else ""
            report.skipped.append((row.id or f"meta.csv line {row.line}", f"{errors[0]}{more}"))
            continue
        report.warnings.extend(str(w) for w in check.warnings)
        report.warnings.extend(
            str(w) for w in event_warnings(row, check.table.time, root / META_FILE)
        )
        episodes.append(_episode(row, check.table))
        kept = () if extra_columns == "keep" else check.extra_names
        remarks.add(episodes[-1].period, check.derived_velocities, kept)
    report.warnings.extend(f"{root}: {line}" for line in remarks.messages())
    return Dataset(episodes, root=str(root), report=report)


def _episode(row: MetaRow, table: EpisodeTable) -> Episode:
    phases = None
    if row.phase_starts:
        phases = np.zeros(table.time.shape, dtype=np.int8)
        for code, start in sorted(row.phase_starts.items()):
            phases[table.time >= start] = code
    meta = dict(row.meta)
    if table.extra:
        meta[EXTRA_META_KEY] = table.extra
    return Episode(
        id=row.id, outcome=row.outcome, signals=table.signals, time=table.time, channels=CHANNELS,
        period=row.period if row.period is not None else table.period, phases=phases,
        events=row.events, source=row.source, meta=meta,
    )  # fmt: skip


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
