"""The public collar dataset's folder layout and the project's meta.csv schema.

A dataset is a folder::

    meta.csv        one row per episode: its id and outcome (and the optional fields below)
    data/<id>.csv   one file per episode, the 19 columns time,x,y,z,...,vrotz

**Tolerant** where real files vary: column names in any case and any order, an empty
trailing column from a trailing comma, a UTF-8 byte-order mark, CRLF line ends, blank
lines, extra columns (ignored by default, named in one warning; ``extra_columns="keep"`` stores each one in
``episode.meta["extra"][name]`` as a float64 array, or a str array when it is not
numeric); the id column of ``meta.csv`` under common names (:data:`~collar_gym.data.meta_csv.ID_COLUMNS`, values
with or without ``.csv``; of two such columns the one whose cells name the files) matched to the
file stems (exactly, else ignoring case and Unicode normalisation, :func:`file_key`; a file is
matched to one row only); the
label column under common names (:data:`~collar_gym.data.meta_csv.LABEL_COLUMNS`; of two such columns the one
whose cells spell outcomes) and spellings (``Mounted``,
``MOUNTED``, ``not mounted``, ``NotMounted``, ``Jammed``...). A file in ``data/`` that
``meta.csv`` does not list is reported by name (:attr:`~collar_gym.data.LoadReport.unlisted`) and not used.
Columns of ``meta.csv`` that are neither the id, the label nor the project's schema below
go into ``episode.meta`` as strings, under their header name (but for ``extra``, reserved for
the extra data columns).

**Strict** where the data is wrong: every such problem is a :class:`~collar_gym.data.DataError` naming the
file, the line and the column, and what was expected.

**The project's meta.csv schema**, written by :func:`~collar_gym.data.write_dataset` and read back exactly:

========================= ===========================================================
``id``                    the episode id, the stem of its data file
``outcome``               ``mounted``, ``not_mounted`` or ``jammed``
``source``                where it comes from (``real``, ``sim``...); default ``real``
``period``                the nominal sample period in seconds; default: median time step
``alignment_start``,      seconds at which each phase starts (empty when the phase is
``backspin_start``,       absent); the per-step phase labels are rebuilt from them, and
``screwing_start``        an episode has phase labels when any of the three is filled;
                          the first filled one at or before the first sample, each at
                          or before the last (the labels cover every sample)
``first_contact``,        event times in seconds, empty when absent (a time outside the
``thread_engagement``,    data file's recording is warned about:
``jam_onset``             :attr:`~collar_gym.data.LoadReport.warnings`)
``event_<name>``          any other event of :attr:`~collar_gym.data.Episode.events`
``meta``                  ``episode.meta`` as a JSON object (simulation conditions...)
========================= ===========================================================

Data files are written with ``repr`` for time (float64, exact) and ``%.9g`` for the
float32 signals, which reads back bit for bit.

Reading is split by concern: :mod:`~collar_gym.data.meta_csv` (meta.csv),
:mod:`~collar_gym.data.episode_file` (one data file), :mod:`~collar_gym.data.value_checks`
(its values and sampling), :mod:`~collar_gym.data.matching` (meta.csv rows to files),
:mod:`~collar_gym.data.loader` (:func:`~collar_gym.data.load_dataset`, with the cache); writing is
:mod:`~collar_gym.data.writer`.
"""

from __future__ import annotations

import unicodedata
from typing import Literal

from collar_gym.data.episode import PHASES

OnError = Literal["raise", "skip"]
ExtraColumns = Literal["ignore", "keep"]

META_FILE = "meta.csv"
DATA_DIR = "data"


def file_key(name: str) -> str:
    """A file name as the loader's loose match compares it: case and the Unicode
    normalisation ignored (a macOS zip stores names decomposed, an editor composed)."""
    return unicodedata.normalize("NFC", name).casefold()


#: Phase-boundary columns of the project's schema, by phase code.
PHASE_COLUMNS: tuple[str, ...] = tuple(f"{p}_start" for p in PHASES)
EVENT_PREFIX = "event_"
META_JSON_COLUMN = "meta"
#: The key of ``episode.meta`` that holds the data files' extra columns; reserved, so
#: neither a meta.csv column nor a key of its ``meta`` JSON may take it.
EXTRA_META_KEY = "extra"
