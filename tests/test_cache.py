"""The binary dataset cache: hits without CSV parsing, shared memory-mapped views, invalidation."""

from __future__ import annotations

import mmap
import os

import numpy as np
import pytest

import collar_gym.data.loader as data_loader
from collar_gym.data import load_dataset, write_dataset
from tests.conftest import make_episode


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("COLLAR_GYM_CACHE", str(folder))
    return folder


@pytest.fixture
def folder(tmp_path):
    episodes = [
        make_episode(f"e{i}", o, 40 + i, seed=i)
        for i, o in enumerate(["mounted", "jammed", "not_mounted"])
    ]
    return write_dataset(episodes, tmp_path / "ds")


def entries(cache):
    return sorted(p.name for p in (cache / "datasets").iterdir())


def no_csv_parsing(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("parsed a CSV file")

    monkeypatch.setattr(data_loader, "read_episode_file", refuse)
    monkeypatch.setattr(data_loader, "read_meta", refuse)


def test_second_load_reads_the_cache_without_parsing(folder, cache, monkeypatch):
    first = load_dataset(folder)
    assert len(entries(cache)) == 1
    no_csv_parsing(monkeypatch)
    second = load_dataset(folder)
    assert second.ids == first.ids and second.labels.tolist() == first.labels.tolist()
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a.signals, b.signals)
        np.testing.assert_array_equal(a.phases, b.phases)
        assert a.events == b.events and a.period == b.period


def test_loads_alternating_the_cache_keys_each_keep_their_entry(folder, cache, monkeypatch):
    # one key's load removed the other's entry as stale: every switch parsed the CSV again
    load_dataset(folder)
    load_dataset(folder, cache_key="content")
    assert len(entries(cache)) == 2
    no_csv_parsing(monkeypatch)
    for key in ("stat", "content", "stat"):
        assert len(load_dataset(folder, cache_key=key)) == 3


def test_episodes_are_read_only_views_of_one_memory_map(folder, cache):
    ds = load_dataset(folder)
    bases = set()
    for episode in ds:
        assert not episode.signals.flags.writeable
        base = episode.signals
        while not isinstance(base, mmap.mmap):
            base = base.base
        bases.add(id(base))
    assert len(bases) == 1
    on_disk = np.load(cache / "datasets" / entries(cache)[0] / "signals.npy", mmap_mode="r")
    assert on_disk.shape == (sum(len(e) for e in ds), 18)


def test_a_changed_file_invalidates_the_entry(folder, cache):
    load_dataset(folder)
    old = entries(cache)
    path = folder / "data" / "e1.csv"
    lines = path.read_text().splitlines()
    fields = lines[1].split(",")
    fields[1] = "1" + "0" * (len(fields[1]) - 1)  # same size: only the mtime tells
    lines[1] = ",".join(fields)
    size = path.stat().st_size
    path.write_text("\n".join(lines) + "\n")
    stat = path.stat()
    assert stat.st_size == size
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000))  # even on coarse clocks
    ds = load_dataset(folder)
    assert ds.by_id("e1").channel("x")[0] == np.float32(fields[1])
    assert entries(cache) != old and len(entries(cache)) == 1  # the stale entry is gone


def test_new_file_and_meta_change_invalidate(folder, cache):
    load_dataset(folder)
    (folder / "data" / "stray.csv").write_text("time,x\n")
    with pytest.warns(UserWarning, match="stray.csv"):
        assert load_dataset(folder).report.unlisted == ["stray.csv"]
    (folder / "meta.csv").write_text((folder / "meta.csv").read_text().replace("jammed", "mounted"))
    with pytest.warns(UserWarning):
        assert load_dataset(folder).labels.tolist() == [0, 0, 1]


def test_skip_report_is_cached_and_options_are_separate(folder, cache, monkeypatch):
    (folder / "data" / "e2.csv").write_text("")
    with pytest.warns(UserWarning, match="skipped 1"):
        first = load_dataset(folder, on_error="skip")
    no_csv_parsing(monkeypatch)
    with pytest.warns(UserWarning, match="skipped 1"):
        again = load_dataset(folder, on_error="skip")
    assert again.report.skipped == first.report.skipped and again.ids == ["e0", "e1"]
    with pytest.raises(AssertionError, match="parsed a CSV"):  # strict mode has its own entry
        load_dataset(folder)


def test_no_cache_writes_nothing(folder, cache):
    load_dataset(folder, cache=False)
    assert not (cache / "datasets").exists()


def test_dataset_cache_entry_names_the_entry_load_dataset_writes(folder, cache):
    from collar_gym.data import dataset_cache_entry

    assert not dataset_cache_entry(folder).exists()
    load_dataset(folder)
    assert entries(cache) == [dataset_cache_entry(folder).name]
    assert (dataset_cache_entry(folder) / "signals.npy").is_file()
    assert dataset_cache_entry(folder, extra_columns="keep") != dataset_cache_entry(folder)
    load_dataset(folder, extra_columns="keep")
    assert dataset_cache_entry(folder, extra_columns="keep").is_dir()


def test_dataset_cache_entry_takes_load_datasets_defaults():
    import inspect

    from collar_gym.data import dataset_cache_entry

    entry = inspect.signature(dataset_cache_entry).parameters
    load = inspect.signature(load_dataset).parameters
    shared = set(entry) - {"path"}
    assert shared == set(load) - {"path", "cache"}
    assert {n: entry[n].default for n in shared} == {n: load[n].default for n in shared}
