"""The Optuna storage of a study run: a file on this machine or a database shared by many.

``storage=None`` keeps the studies in ``<out>/optuna.db`` (SQLite). Any Optuna storage URL
works as well: ``sqlite:///path.db``, ``postgresql://user:pw@host/db``,
``mysql+pymysql://user:pw@host/db`` (with the database's driver installed) for RDB storage
with heartbeats (:class:`Heartbeat`; not SQLite, which one process uses at a time), so a
trial of a killed worker is failed and retried;
or ``journal:PATH`` for an append-only journal file (:class:`optuna.storages.JournalStorage`),
which several processes on one file system can share without a database server (no
heartbeats there). Several processes or machines running the same command on one storage
work on the same studies (:mod:`classifiers.slots`, :mod:`classifiers.workers`).

Worker processes forked from a process that opened a database must not touch its pooled
connections, which they share with it: every engine :func:`open_storage` makes gets a new,
empty pool in a forked child (SQLAlchemy's recipe for ``os.fork``).
"""

from __future__ import annotations

import os
import re
import time
import warnings
import weakref
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from optuna.exceptions import ExperimentalWarning
from optuna.storages import (
    BaseStorage,
    JournalStorage,
    RDBStorage,
    RetryHeartbeatStaleTrialCallback,
)
from optuna.storages.journal import JournalFileBackend
from sqlalchemy.exc import IntegrityError, NoSuchModuleError, SQLAlchemyError

if TYPE_CHECKING:
    from sqlalchemy.engine import Engine

#: Default SQLite file of a study run, inside its output folder.
DEFAULT_DB = "optuna.db"

JOURNAL_PREFIX = "journal:"

#: What ``--storage`` takes, for the one-line error of a storage that cannot be opened.
EXPECTED = (
    "expected sqlite:///PATH, postgresql://USER[:PASSWORD]@HOST[:PORT]/DB (or another "
    "SQLAlchemy database URL whose driver is installed), or journal:PATH"
)


def shown_url(storage: str) -> str:
    """``storage`` as it may be printed or written to a report: a URL's password masked.

    :param storage: a storage URL or ``journal:PATH``.
    """
    # greedy up to the last "@": a password may hold an unencoded "@"
    shown = re.sub(r"^([A-Za-z][\w+.-]*://[^:/@]*):.*@", r"\1:***@", storage)
    # a driver's query parameter (postgresql://u@h/db?password=...)
    return re.sub(r"([?&]password=)[^&]*", r"\1***", shown, flags=re.IGNORECASE)


def _refused(storage: str, reason: str) -> ValueError:
    return ValueError(f"--storage {shown_url(storage)}: {reason}; {EXPECTED}")


@dataclass(frozen=True)
class Heartbeat:
    """Heartbeats of database storages other than SQLite: how a dead worker's trial is found and retried.

    A running trial's worker records a beat every ``interval`` seconds; a trial without one
    for ``grace`` seconds is failed by the next worker that looks
    (:func:`optuna.storages.fail_stale_trials`) and queued once more, same configuration, by
    :class:`optuna.storages.RetryHeartbeatStaleTrialCallback` (at most ``max_retry`` times).

    :param interval: seconds between beats.
    :param grace: seconds without a beat after which a trial is stale.
    :param max_retry: retries of one configuration.
    """

    interval: int = 60
    grace: int = 180
    max_retry: int = 3


def open_storage(
    storage: str | None, out: str | Path, heartbeat: Heartbeat = Heartbeat()
) -> BaseStorage:
    """The Optuna storage a study run uses.

    :param storage: None (a SQLite file ``optuna.db`` in ``out``), an RDB URL
        (``sqlite:///``, ``postgresql://``, ``mysql://``...) or ``journal:PATH``.
    :param out: the output folder, for the default SQLite file.
    :param heartbeat: heartbeat settings of database servers (SQLite has none).
    :raises ValueError: in one line, for a string that is neither or a storage that cannot
        be opened (no such folder, unknown database kind, missing driver, no server).
    """
    if storage is None:
        Path(out).mkdir(parents=True, exist_ok=True)
        storage = f"sqlite:///{Path(out).resolve() / DEFAULT_DB}"
    if storage.startswith(JOURNAL_PREFIX):
        path = Path(storage_file(storage)).expanduser()
        if not path.name:
            raise _refused(storage, "no file path after journal:")
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            return JournalStorage(JournalFileBackend(str(path)))
        except OSError as err:
            raise _refused(storage, f"cannot write {path}: {err.strerror or err}") from None
    if "://" not in storage:
        raise _refused(storage, "neither a URL nor journal:PATH")
    _check_sqlite_path(storage)
    # heartbeats let another run retry a trial whose worker died mid-trial (an
    # "experimental" Optuna feature, stable in use: its warnings are silenced); SQLite has
    # none: one process uses it, whose dead trials the next run fails at once
    # (:func:`classifiers.workers.fail_orphaned_trials`)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExperimentalWarning)
        beats = {} if storage.startswith("sqlite") else {
            "heartbeat_interval": heartbeat.interval, "grace_period": heartbeat.grace,
            "heartbeat_stale_trial_callback": RetryHeartbeatStaleTrialCallback(
                max_retry=heartbeat.max_retry
            ),
        }  # fmt: skip
        for tries_left in reversed(range(SCHEMA_TRIES)):
            try:
                rdb = RDBStorage(storage, **beats)
                break
            except (SQLAlchemyError, ImportError) as err:
                if not (tries_left and _schema_race(err)):
                    raise _refused(storage, _reason(err)) from None
            time.sleep(0.2)
    _ENGINES.add(rdb.engine)
    return rdb


#: Attempts at opening a database whose tables another worker is creating at the same moment.
SCHEMA_TRIES = 5


def _schema_race(err: BaseException) -> bool:
    """Whether opening a database failed because another process was creating Optuna's
    tables in it at the same moment (workers started at once on a fresh database: the
    server refuses the second ``CREATE TABLE`` of a name, e.g. PostgreSQL's "duplicate key
    value violates unique constraint pg_type_typname_nsp_index"); opening it again finds
    the tables made."""
    return isinstance(err, IntegrityError) or "already exists" in str(err)


def storage_file(storage: str) -> str | None:
    """The file a ``journal:PATH`` or ``sqlite:///PATH`` storage keeps its studies in, as
    written (empty when none is written); None for any other storage (a database server).

    :param storage: a storage URL or ``journal:PATH``.
    """
    if storage.startswith(JOURNAL_PREFIX):
        return storage[len(JOURNAL_PREFIX) :]
    if storage.startswith("sqlite:///"):
        return storage[len("sqlite:///") :].split("?")[0]  # a URL's query names no file
    return None


def _check_sqlite_path(storage: str) -> None:
    """Refuse a SQLite URL without a file (an in-memory database, lost at exit) or whose
    folder does not exist, before SQLAlchemy's "unable to open database file"."""
    if not storage.startswith("sqlite:"):
        return
    if not storage.startswith("sqlite:///"):
        raise _refused(storage, "a SQLite file needs three slashes: sqlite:///FILE")
    path = storage_file(storage)
    if not path or path == ":memory:":
        raise _refused(storage, "no file: the studies would live in memory and be lost at exit")
    folder = Path(path).expanduser().resolve().parent
    if not folder.is_dir():
        raise _refused(storage, f"the folder {folder} does not exist")


def _reason(err: BaseException) -> str:
    """The first line of what the database (driver) said, without SQLAlchemy's wrapping."""
    if isinstance(err, NoSuchModuleError):
        return f"unknown database kind ({err})"
    orig = getattr(err, "orig", None)
    text = str(orig if orig is not None else err).strip()
    return text.splitlines()[0] if text else type(err).__name__


#: The database engines this process opened: a forked worker process must not use or close
#: their pooled connections, which it shares with its parent (:func:`_forget_engines`).
_ENGINES: weakref.WeakSet[Engine] = weakref.WeakSet()


def _forget_engines() -> None:
    """In a forked child: new, empty pools for the parent's engines (SQLAlchemy's recipe for
    ``os.fork``), so that the child neither sends on nor closes the parent's connections."""
    for engine in list(_ENGINES):
        engine.dispose(close=False)


os.register_at_fork(after_in_child=_forget_engines)
