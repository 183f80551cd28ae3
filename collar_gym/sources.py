"""Where the project's episodes come from: a given folder, the real data, or the simulator."""

from __future__ import annotations

from pathlib import Path

from collar_gym.data import Dataset, load_dataset
from collar_gym.paths import DATA_ENV, real_data_dir


def resolve_dataset(path: str | Path | None = None) -> Dataset:
    """The dataset to work on.

    :param path: a folder in the public layout; when None, ``$COLLAR_GYM_DATA`` if set, else
        the simulated default dataset (:func:`collar_gym.simulation.default_dataset`, generated
        once into the user cache on first use).
    :raises DataError: when the chosen folder cannot be loaded.
    """
    if path is not None:
        return load_dataset(path)
    real = real_data_dir()
    if real is not None:
        if not real.exists():
            raise FileNotFoundError(f"${DATA_ENV} points at {real}, which does not exist")
        return load_dataset(real)
    from collar_gym.simulation import default_dataset

    return default_dataset()


def describe_source(path: str | Path | None = None) -> str:
    """Where :func:`resolve_dataset` takes the episodes from, in words, for reports and logs.

    :param path: as for :func:`resolve_dataset`.
    """
    if path is not None:
        return str(path)
    real = real_data_dir()
    if real is not None:
        return f"{real} (${DATA_ENV})"
    return "the embedded default dataset (simulated on first use, then cached)"


def dataset_folder(path: str | Path | None = None) -> Path:
    """The folder :func:`resolve_dataset` reads: ``path``, else ``$COLLAR_GYM_DATA``, else the
    simulated default dataset's (simulated into the user cache on first use).

    :param path: as for :func:`resolve_dataset`.
    """
    if path is not None:
        return Path(path)
    real = real_data_dir()
    if real is not None:
        return real
    from collar_gym.simulation import default_dataset

    return Path(default_dataset().root)
