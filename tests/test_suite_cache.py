"""The suite's caches live in a temporary folder, never in the user's cache directory."""

from __future__ import annotations

import os
from pathlib import Path

import platformdirs
import pytest

from collar_gym.data import load_dataset, write_dataset
from collar_gym.paths import CACHE_ENV, cache_dir
from tests.conftest import make_episode


def test_the_cache_is_the_sessions_temporary_folder(_temporary_cache, tmp_path):
    assert os.environ[CACHE_ENV] == str(_temporary_cache) and cache_dir() == _temporary_cache
    assert cache_dir() != Path(platformdirs.user_cache_dir("collar-gym"))
    folder = write_dataset([make_episode("a", "mounted")], tmp_path / "ds")
    load_dataset(folder)
    assert any((_temporary_cache / "datasets").iterdir())  # the load's entry landed there


def test_a_cache_folder_that_cannot_be_made_is_named(tmp_path, monkeypatch):
    (tmp_path / "afile").write_text("mine")
    for bad in (tmp_path / "afile", tmp_path / "afile" / "sub"):  # FileExists, NotADirectory
        monkeypatch.setenv(CACHE_ENV, str(bad))
        with pytest.raises(FileExistsError, match=rf"\$COLLAR_GYM_CACHE={bad}: cannot be made a"):
            cache_dir()
