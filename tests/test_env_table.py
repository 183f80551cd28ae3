"""CollarScrew-v0's replay table: built once per dataset folder, memory-mapped by every env."""

from __future__ import annotations

import json

import numpy as np
import pytest

from collar_gym.data import write_dataset
from collar_gym.envs.collar_screw import CollarScrewEnv


@pytest.fixture
def folder(tmp_path, monkeypatch, small_dataset):
    monkeypatch.setenv("COLLAR_GYM_CACHE", str(tmp_path / "cache"))
    return write_dataset(small_dataset, tmp_path / "data")


def test_envs_on_a_folder_share_one_mapped_table(folder, small_dataset):
    first = CollarScrewEnv(dataset=folder, window=16)
    tables = list((folder.parent / "cache" / "datasets").glob("*/env/*/table.npy"))
    assert len(tables) == 1
    second = CollarScrewEnv(dataset=str(folder), window=16, split="test")
    assert (
        not second._source.table.data.flags.owndata
        and not second._source.table.data.flags.writeable
    )
    # the same table and statistics as an env built in memory from the same episodes
    in_memory = CollarScrewEnv(dataset=small_dataset, window=16, split="test")
    np.testing.assert_allclose(second.mean, in_memory.mean, rtol=1e-6)
    np.testing.assert_allclose(
        second._source.table.data, in_memory._source.table.data, rtol=1e-5, atol=1e-6
    )
    for env in (first, second, in_memory):
        env.reset(seed=0)
    assert second.dataset.ids == in_memory.dataset.ids
    a, b = second.reset(seed=4), in_memory.reset(seed=4)
    np.testing.assert_array_equal(a[0]["signals"], b[0]["signals"])
    assert a[1]["episode_id"] == b[1]["episode_id"]


def test_another_window_or_channel_set_gets_its_own_table(folder):
    CollarScrewEnv(dataset=folder, window=16)
    CollarScrewEnv(dataset=folder, window=8)
    CollarScrewEnv(dataset=folder, window=8, channels="ft+rot")
    assert len(list((folder.parent / "cache" / "datasets").glob("*/env/*/table.npy"))) == 3


def test_a_broken_table_is_rebuilt_with_a_warning(folder):
    CollarScrewEnv(dataset=folder, window=16)
    (table,) = (folder.parent / "cache" / "datasets").glob("*/env/*/table.npy")
    table.write_bytes(b"not a table")
    with pytest.warns(UserWarning, match="ignoring a broken table cache"):
        env = CollarScrewEnv(dataset=folder, window=16)
    assert np.isfinite(env.reset(seed=0)[0]["signals"]).all()


def test_a_table_of_the_wrong_shape_is_rebuilt_with_a_warning(folder):
    CollarScrewEnv(dataset=folder, window=16)
    (table,) = (folder.parent / "cache" / "datasets").glob("*/env/*/table.npy")
    good = np.load(table)
    np.save(table, good[:-1])  # a readable array, one row short
    with pytest.warns(UserWarning, match=r"table\.npy holds float32 .*expected float32"):
        env = CollarScrewEnv(dataset=folder, window=16)
    np.testing.assert_array_equal(env._source.table.data, good)


def test_envs_given_one_dataset_object_share_its_table(small_dataset):
    first = CollarScrewEnv(dataset=small_dataset, window=16)
    second = CollarScrewEnv(dataset=small_dataset, window=16, split="test")
    other = CollarScrewEnv(dataset=small_dataset, window=8)
    assert (
        second._source.table is first._source.table
        and other._source.table is not first._source.table
    )
    assert not first._source.table.data.flags.writeable


def test_statistics_of_another_channel_count_are_rebuilt_with_a_warning(folder):
    first = CollarScrewEnv(dataset=folder, window=16)
    (stats,) = (folder.parent / "cache" / "datasets").glob("*/env/*/stats.json")
    state = json.loads(stats.read_text())
    stats.write_text(json.dumps({k: v[:-1] for k, v in state.items()}))  # one channel short
    with pytest.warns(UserWarning, match=r"stats\.json holds statistics of 5 channels, expected 6"):
        env = CollarScrewEnv(dataset=folder, window=16)
    np.testing.assert_array_equal(env.mean, first.mean)
    assert env.mean.shape == env.std.shape == (len(env.channels),)
