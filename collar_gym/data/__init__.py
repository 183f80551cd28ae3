"""The data layer: episodes, datasets, the public layout's loader and writer."""

from collar_gym.data.channels import (
    CHANNEL_GROUPS,
    CHANNELS,
    COLUMNS,
    FT_CHANNELS,
    ROTATION_CHANNEL,
    UNITS,
    resolve_channels,
)
from collar_gym.data.dataset import SPLIT_SEED, TEST_SIZE, Dataset, LoadReport, check_split
from collar_gym.data.episode import CLASSES, EVENTS, PHASES, SAMPLE_PERIOD, Episode, Outcome
from collar_gym.data.errors import DataError
from collar_gym.data.loader import dataset_cache_entry, load_dataset
from collar_gym.data.validate import Problem, validate_dataset
from collar_gym.data.writer import write_dataset

__all__ = [
    "CHANNELS", "CHANNEL_GROUPS", "CLASSES", "COLUMNS", "EVENTS", "FT_CHANNELS", "PHASES",
    "ROTATION_CHANNEL", "SAMPLE_PERIOD", "SPLIT_SEED", "TEST_SIZE", "UNITS",
    "DataError", "Dataset", "Episode", "LoadReport", "Outcome", "Problem", "check_split",
    "dataset_cache_entry", "load_dataset", "resolve_channels", "validate_dataset", "write_dataset",
]  # fmt: skip
