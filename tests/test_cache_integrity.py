"""The dataset cache never serves a broken entry: cheap checks, checksums, repair, content key."""

from __future__ import annotations

import json
import os
import warnings

import numpy as np
import pytest
from typer.testing import CliRunner

from agents.cli import app
from collar_gym.data import cache as data_cache
from collar_gym.data import load_dataset, write_dataset
from collar_gym.data.loader import dataset_cache_entry
from tests.conftest import make_episode


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("COLLAR_GYM_CACHE", str(folder))
    monkeypatch.delenv(data_cache.CACHE_KEY_ENV, raising=False)
    return folder


@pytest.fixture
def folder(tmp_path):
    episodes = [
        make_episode(f"e{i}", o, 40 + i, seed=i)
        for i, o in enumerate(["mounted", "jammed", "not_mounted", "mounted"])
    ]
    return write_dataset(episodes, tmp_path / "ds")


def entry(cache):
    (only,) = [p for p in (cache / "datasets").iterdir() if ".tmp-" not in p.name]
    return only


def load_quiet(folder, **kwargs):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ds = load_dataset(folder, **kwargs)
    return ds, [str(w.message) for w in caught]


def truncate(path):
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def garble_header(path):
    data = bytearray(path.read_bytes())
    data[12:40] = b"{'descr': '<f4', 'shape': ("  # an unterminated header dict
    path.write_bytes(bytes(data))


def overwrite_middle(path):
    data = bytearray(path.read_bytes())
    middle = len(data) // 2
    data[middle : middle + 16] = b"\xff" * 16  # NaN bit patterns in float32
    path.write_bytes(bytes(data))


def garble_json(path):
    path.write_text(path.read_text()[:-20])


def shift_offset(path):
    index = json.loads(path.read_text())
    index["episodes"][2]["offset"] += 3
    path.write_text(json.dumps(index))


def shift_offset_keep_checksum(path):
    index = json.loads(path.read_text())
    index["episodes"][2]["offset"] += 3
    index["crc32"] = data_cache._index_crc(index)  # a consistent-looking but wrong index
    path.write_text(json.dumps(index))


@pytest.mark.parametrize(
    "name, damage",
    [
        ("signals.npy", truncate),
        ("phases.npy", truncate),
        ("index.json", garble_json),
        ("signals.npy", garble_header),
        ("phases.npy", garble_header),
        ("signals.npy", overwrite_middle),
        ("time.npy", overwrite_middle),
        ("index.json", shift_offset),
        ("index.json", shift_offset_keep_checksum),
        ("time.npy", lambda p: p.unlink()),
        ("signals.npy", lambda p: p.write_bytes(b"")),
    ],
)
def test_a_broken_entry_is_rebuilt_with_one_warning(folder, cache, name, damage):
    expected, _ = load_quiet(folder, cache=False)
    load_dataset(folder)
    damage(entry(cache) / name)
    ds, said = load_quiet(folder)
    assert len(said) == 1 and "broken dataset cache entry" in said[0] and name in said[0], said
    for a, b in zip(expected, ds, strict=True):
        np.testing.assert_array_equal(a.signals, b.signals)
        np.testing.assert_array_equal(a.time, b.time)
        np.testing.assert_array_equal(a.phases, b.phases)
    # repaired: the next loads are silent and read the new entry, checksums included
    data_cache.forget_checks()
    again, said = load_quiet(folder)
    assert said == []
    assert (
        data_cache.DatasetCache(folder, {"on_error": "raise", "extra_columns": "ignore"}).verify()
        is None
    )
    np.testing.assert_array_equal(again[3].signals, expected[3].signals)


def test_bit_changes_are_caught_on_first_use_in_a_process(folder, cache):
    expected, _ = load_quiet(folder, cache=False)
    load_dataset(folder)
    path = entry(cache) / "signals.npy"
    stat = path.stat()
    data = bytearray(path.read_bytes())
    data[-8] ^= 0x01  # one bit of the last episode's last sample
    path.write_bytes(bytes(data))
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns))  # size and mtime as before
    data_cache.forget_checks()  # as in a new process
    ds, said = load_quiet(folder)
    assert len(said) == 1 and "episode e3" in said[0], said
    np.testing.assert_array_equal(ds[3].signals, expected[3].signals)


def test_validate_cache_checks_every_checksum(folder, cache):
    load_dataset(folder)
    result = CliRunner().invoke(app, ["data", "validate", "--cache", str(folder)])
    assert result.exit_code == 0, result.output
    assert "(on_error=raise, extra_columns=ignore, cache_key=stat): valid" in result.output
    # the skipping load's entry (data describe's) and the content key's are checked too
    load_dataset(folder, on_error="skip")
    load_dataset(folder, cache_key="content")
    result = CliRunner().invoke(app, ["data", "validate", "--cache", str(folder)])
    assert "(on_error=skip, extra_columns=ignore, cache_key=stat): valid" in result.output
    assert "(on_error=raise, extra_columns=ignore, cache_key=content): valid" in result.output
    assert result.output.count("valid, every checksum matches") == 3
    path = dataset_cache_entry(folder) / "signals.npy"  # the strict load's
    stat = path.stat()
    data = bytearray(path.read_bytes())
    data[-8] ^= 0x01
    path.write_bytes(bytes(data))
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    # this process verified the entry already: the deep check still reads every checksum
    result = CliRunner().invoke(app, ["data", "validate", "--cache", str(folder)])
    assert result.exit_code == 1
    assert "episode e3 do not match their checksum" in result.output
    assert "Traceback" not in result.output


def _edit_keeping_size_and_mtime(path):
    stat = path.stat()
    text = path.read_text()
    lines = text.splitlines()
    fields = lines[1].split(",")
    fields[1] = ("9" if fields[1][0] != "9" else "8") + fields[1][1:]
    lines[1] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n")
    assert path.stat().st_size == stat.st_size
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns))
    return np.float32(fields[1])


def test_the_stat_key_serves_an_in_place_edit_stale(folder, cache):
    """The documented limitation of the default key."""
    before = load_dataset(folder).by_id("e1").channel("x")[0]
    _edit_keeping_size_and_mtime(folder / "data" / "e1.csv")
    assert load_dataset(folder).by_id("e1").channel("x")[0] == before


@pytest.mark.parametrize("how", ["argument", "environment"])
def test_the_content_key_sees_an_in_place_edit(folder, cache, monkeypatch, how):
    kwargs = {"cache_key": "content"} if how == "argument" else {}
    if how == "environment":
        monkeypatch.setenv(data_cache.CACHE_KEY_ENV, "content")
    load_dataset(folder, **kwargs)
    value = _edit_keeping_size_and_mtime(folder / "data" / "e1.csv")
    assert load_dataset(folder, **kwargs).by_id("e1").channel("x")[0] == value


def test_a_bad_cache_key_is_refused(folder, cache, monkeypatch):
    with pytest.raises(ValueError, match="cache_key='mtime'"):
        load_dataset(folder, cache_key="mtime")
    monkeypatch.setenv(data_cache.CACHE_KEY_ENV, "sha")
    with pytest.raises(ValueError, match="COLLAR_GYM_CACHE_KEY='sha'"):
        load_dataset(folder)


def test_a_valid_entry_stored_first_by_another_process_is_kept(folder, cache):
    load_dataset(folder)
    first = entry(cache)
    inode = (first / "signals.npy").stat().st_ino
    store = data_cache.DatasetCache(folder, {"on_error": "raise", "extra_columns": "ignore"})
    ds = store.store(load_dataset(folder, cache=False))
    assert (entry(cache) / "signals.npy").stat().st_ino == inode and len(ds) == 4


def test_the_environment_loads_past_a_broken_entry(tmp_path, cache):
    import gymnasium as gym

    episodes = [
        make_episode(f"e{i:02d}", o, 60, seed=i)
        for i, o in enumerate(["mounted"] * 10 + ["not_mounted"] * 5 + ["jammed"] * 5)
    ]
    folder = write_dataset(episodes, tmp_path / "env_ds")
    load_dataset(folder)
    truncate(entry(cache) / "signals.npy")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = gym.make("collar_gym:CollarScrew-v0", dataset=folder)
        env.reset(seed=0)
        env.step(0)
    said = [str(w.message) for w in caught if "cache" in str(w.message)]
    assert len(said) == 1 and "broken dataset cache entry" in said[0], said
