"""``collar-screw simulate`` leaves no worker behind when it is killed or interrupted."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

COMMAND = Path(sys.executable).with_name("collar-screw")


def children(pid: int) -> list[int]:
    """Live (not zombie) processes whose parent is ``pid``."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            fields = stat.rsplit(")", 1)[1].split()  # after "pid (comm)": state, ppid, ...
            if int(fields[1]) == pid and fields[0] != "Z":
                found.append(int(entry.name))
    return found


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"  # a zombie has ended; only its exit status waits to be collected


def wait_for(condition, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.1)
    return condition()


#: Runs its arguments (``os.execv``, so the pid stays) with SIGINT at its default, as a
#: terminal starts a command. A suite run as a background job of a script, or under nohup,
#: ignores SIGINT; a child inherits that, Python then installs no KeyboardInterrupt handler
#: and Ctrl-C is ignored, as a Unix program started that way should ignore it.
AS_FROM_A_TERMINAL = (
    "import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); "
    "os.execv(sys.argv[1], sys.argv[1:])"
)


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads the process table from /proc")
@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGINT])
def test_workers_end_with_the_parent(tmp_path, how):
    parent = subprocess.Popen(
        [sys.executable, "-c", AS_FROM_A_TERMINAL, COMMAND, "simulate",
         "--out", tmp_path / "sim", "--episodes", "400", "--workers", "2"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        env={**os.environ, "COLLAR_GYM_CACHE": str(tmp_path / "cache")},
    )  # fmt: skip
    workers: list[int] = []
    try:
        assert wait_for(lambda: len(children(parent.pid)) == 2, 120), "the workers never started"
        workers = children(parent.pid)
        time.sleep(1.0)  # they are simulating now
        os.kill(parent.pid, how)
        parent.wait(60)
        assert wait_for(lambda: not any(alive(w) for w in workers), 20), [
            w for w in workers if alive(w)
        ]
        assert not (tmp_path / "sim" / "meta.csv").exists()  # nothing half written either
    finally:
        parent.kill()
        parent.wait()
        for w in workers:  # a failed run leaves nothing behind either
            if alive(w):
                os.kill(w, signal.SIGKILL)


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads the process table from /proc")
def test_a_worker_that_dies_is_one_line(tmp_path):
    # a killed worker ended in a BrokenProcessPool traceback (and a second one at exit)
    parent = subprocess.Popen(
        [COMMAND, "simulate", "--out", tmp_path / "sim", "--episodes", "400", "--workers", "2"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "COLLAR_GYM_CACHE": str(tmp_path / "cache")},
    )  # fmt: skip
    try:
        assert wait_for(lambda: len(children(parent.pid)) == 2, 120), "the workers never started"
        os.kill(children(parent.pid)[0], signal.SIGKILL)
        _, err = parent.communicate(timeout=60)
    finally:
        parent.kill()
        parent.wait()
    assert parent.returncode == 1 and "Traceback" not in err, err
    assert "error: a simulation worker process died" in " ".join(err.split())
    assert not (tmp_path / "sim").exists()
