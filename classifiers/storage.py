"""The Optuna storage of a study run: a file on this machine or a database shared by many.

``storage=None`` keeps the studies in ``<out>/optuna.db`` (SQLite). Any Optuna storage URL
works as well: ``sqlite:///path.db``, ``postgresql://user:pw@host/db``,
``mysql+pymysql://user:pw@host/db`` (with the database's driver installed) for RDB storage
with heartbeats (:class:`Heartbeat`), so a trial of a killed worker is failed and retried;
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

if TYPE_CHECKING:
    from sqlalchemy.engine import Engine

#: Default SQLite file of a study run, inside its output folder.
DEFAULT_DB = "optuna.db"

JOURNAL_PREFIX = "journal:"


@dataclass(frozen=True)
class Heartbeat:
    """Heartbeats of RDB storages: how a dead worker's trial is found and retried.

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
    :param heartbeat: heartbeat settings of RDB storages.
    :raises ValueError: for a string that is neither.
    """
    if storage is None:
        Path(out).mkdir(parents=True, exist_ok=True)
        storage = f"sqlite:///{Path(out).resolve() / DEFAULT_DB}"
    if storage.startswith(JOURNAL_PREFIX):
        path = Path(storage[len(JOURNAL_PREFIX) :]).expanduser()
        if not path.name:
            raise ValueError(f"storage {storage!r}: expected journal:PATH with a file path")
        path.parent.mkdir(parents=True, exist_ok=True)
        return JournalStorage(JournalFileBackend(str(path)))
    if "://" not in storage:
        raise ValueError(
            f"storage {storage!r}: expected an Optuna storage URL (sqlite:///FILE, "
            "postgresql://..., mysql://...) or journal:PATH"
        )
    # heartbeats let another run retry a trial whose worker died mid-trial (an
    # "experimental" Optuna feature, stable in use: its warnings are silenced)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExperimentalWarning)
        rdb = RDBStorage(
            storage,
            heartbeat_interval=heartbeat.interval,
            grace_period=heartbeat.grace,
            heartbeat_stale_trial_callback=RetryHeartbeatStaleTrialCallback(
                max_retry=heartbeat.max_retry
            ),
        )
    _ENGINES.add(rdb.engine)
    return rdb


#: The database engines this process opened: a forked worker process must not use or close
#: their pooled connections, which it shares with its parent (:func:`_forget_engines`).
_ENGINES: weakref.WeakSet[Engine] = weakref.WeakSet()


def _forget_engines() -> None:
    """In a forked child: new, empty pools for the parent's engines (SQLAlchemy's recipe for
    ``os.fork``), so that the child neither sends on nor closes the parent's connections."""
    for engine in list(_ENGINES):
        engine.dispose(close=False)


os.register_at_fork(after_in_child=_forget_engines)
