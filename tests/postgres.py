"""A throwaway PostgreSQL cluster for the tests: initdb, pg_ctl on 127.0.0.1, removed afterwards.

The server refuses to run as root: as root, the cluster belongs to the ``postgres`` system
user (the distribution package's) and its commands run through ``runuser``.
"""

from __future__ import annotations

import glob
import os
import shutil
import socket
import subprocess
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

SYSTEM_USER = "postgres"


def find_bin(name: str) -> str | None:
    """A PostgreSQL program on PATH, else in the Debian package's folder."""
    found = shutil.which(name)
    if found:
        return found
    candidates = sorted(glob.glob(f"/usr/lib/postgresql/*/bin/{name}"))
    return candidates[-1] if candidates else None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Cluster:
    """A running cluster: :meth:`database` creates an empty database and gives its URL."""

    def __init__(self, root: Path, port: int, as_user: list[str]) -> None:
        self.root, self.port, self.as_user, self.n = root, port, as_user, 0

    def run(self, *args: str) -> None:
        subprocess.run(
            [*self.as_user, *args], check=True, capture_output=True, text=True, cwd=self.root
        )

    def database(self) -> str:
        self.n += 1
        name = f"test{self.n}"
        self.run(
            find_bin("createdb"), "-h", "127.0.0.1", "-p", str(self.port), "-U", "postgres", name
        )
        return f"postgresql://postgres@127.0.0.1:{self.port}/{name}"


@pytest.fixture(scope="session")
def postgres() -> Iterator[Cluster]:
    """A PostgreSQL server for the session (skipped, saying why, where none can be started)."""
    initdb, pg_ctl = find_bin("initdb"), find_bin("pg_ctl")
    if initdb is None or pg_ctl is None:
        pytest.skip("no PostgreSQL binaries (initdb, pg_ctl): install the postgresql package")
    pytest.importorskip(
        "psycopg", reason="no PostgreSQL driver: pip install 'collar-gym[postgres]'"
    )
    root = Path(tempfile.mkdtemp(prefix="collar-pg-"))
    as_user: list[str] = []
    if os.geteuid() == 0:
        shutil.chown(root, SYSTEM_USER)
        as_user = ["runuser", "-u", SYSTEM_USER, "--"]
    port = _free_port()
    data = root / "data"
    cluster = Cluster(root, port, as_user)
    try:
        cluster.run(initdb, "-D", str(data), "-U", "postgres", "-A", "trust", "-E", "UTF8")
        cluster.run(
            pg_ctl, "-D", str(data), "-l", str(root / "server.log"), "-w", "-t", "60",
            "-o", f"-c listen_addresses=127.0.0.1 -p {port} -k {root} -c fsync=off", "start",
        )  # fmt: skip
    except subprocess.CalledProcessError as err:
        shutil.rmtree(root, ignore_errors=True)
        raise RuntimeError(f"could not start PostgreSQL: {err.stderr or err.stdout}") from None
    try:
        yield cluster
    finally:
        subprocess.run(
            [*as_user, pg_ctl, "-D", str(data), "-m", "immediate", "-w", "stop"],
            capture_output=True, cwd=root,
        )  # fmt: skip
        shutil.rmtree(root, ignore_errors=True)
