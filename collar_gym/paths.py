"""Where collar-gym keeps its caches and finds the real dataset."""

from __future__ import annotations

import os
from pathlib import Path

import platformdirs

#: Environment variable overriding the cache folder (default: the user cache directory).
CACHE_ENV = "COLLAR_GYM_CACHE"
#: Environment variable pointing at the real dataset (a folder with meta.csv and data/).
DATA_ENV = "COLLAR_GYM_DATA"


def cache_dir() -> Path:
    """The cache folder: ``$COLLAR_GYM_CACHE`` or the platform's user cache directory."""
    override = os.environ.get(CACHE_ENV)
    path = Path(override) if override else Path(platformdirs.user_cache_dir("collar-gym"))
    try:
        path.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError, PermissionError) as error:
        where = f"${CACHE_ENV}={override}" if override else f"the cache folder {path}"
        raise FileExistsError(
            f"{where}: cannot be made a folder ({error.strerror or error}); expected a "
            f"writable folder (set ${CACHE_ENV} to another)"
        ) from None
    return path


def real_data_dir() -> Path | None:
    """The real dataset's folder from ``$COLLAR_GYM_DATA``, or None when unset."""
    value = os.environ.get(DATA_ENV)
    return Path(value).expanduser() if value else None
