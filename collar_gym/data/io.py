"""The data layer's reading and writing API under its historical module name.

A thin facade, kept so that ``from collar_gym.data.io import load_dataset`` keeps working:
the code lives in modules named for what they hold. The layout and the meta.csv schema:
:mod:`collar_gym.data.layout`; meta.csv: :mod:`collar_gym.data.meta_csv`; one data file:
:mod:`collar_gym.data.episode_file` and :mod:`collar_gym.data.value_checks`; meta.csv rows
to files: :mod:`collar_gym.data.matching`; loading: :mod:`collar_gym.data.loader`; writing:
:mod:`collar_gym.data.writer`. New code imports from :mod:`collar_gym.data` or those modules.
"""

from collar_gym.data.dataset import LoadReport, read_only
from collar_gym.data.episode_file import EpisodeTable, FileCheck, read_episode_file
from collar_gym.data.layout import (
    DATA_DIR,
    EVENT_PREFIX,
    META_FILE,
    META_JSON_COLUMN,
    PHASE_COLUMNS,
    ExtraColumns,
    OnError,
)
from collar_gym.data.loader import load_dataset
from collar_gym.data.matching import list_data_files, match_files, unlisted_message
from collar_gym.data.meta_csv import ID_COLUMNS, LABEL_COLUMNS, LABEL_SPELLINGS, MetaRow, read_meta
from collar_gym.data.value_checks import IRREGULAR_STEP, MAX_LISTED
from collar_gym.data.writer import write_dataset

__all__ = [
    "DATA_DIR", "EVENT_PREFIX", "ID_COLUMNS", "IRREGULAR_STEP", "LABEL_COLUMNS",
    "LABEL_SPELLINGS", "MAX_LISTED", "META_FILE", "META_JSON_COLUMN", "PHASE_COLUMNS",
    "EpisodeTable", "ExtraColumns", "FileCheck", "LoadReport", "MetaRow", "OnError",
    "list_data_files", "load_dataset", "match_files", "read_episode_file", "read_meta",
    "read_only", "unlisted_message", "write_dataset",
]  # fmt: skip
