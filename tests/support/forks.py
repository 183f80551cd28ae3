"""Forked children in a fresh interpreter under a timeout, so that a child that hangs fails."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path


def children_finish(setup: str, work: str, folder: Path, timeout: float = 120) -> list[str]:
    """Run ``setup`` in a fresh interpreter, then ``work`` (an expression) in two forked
    children of :func:`agents.common.forks.side_by_side`.

    :param setup: the parent's code, run first.
    :param work: what each child evaluates.
    :param folder: an empty folder; each child that finishes leaves ``done<i>`` there.
    :param timeout: seconds before the interpreter and its children are killed (a hang raises
        ``TimeoutExpired``).
    :return: the names of the files the children left, sorted.
    """
    code = (
        f"{setup}\nfrom pathlib import Path\nfrom agents.common.forks import side_by_side\n"
        f"def job(i):\n    return lambda: ({work}, (Path({str(folder)!r}) / f'done{{i}}').touch())\n"
        "side_by_side({f'job {i}': job(i) for i in range(2)}, processes=2)\n"
    )
    # a session of its own, so that a timeout kills the hung children too, not only their parent
    with subprocess.Popen([sys.executable, "-c", code], start_new_session=True) as run:
        try:
            returncode = run.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(run.pid, signal.SIGKILL)
            raise
    if returncode != 0:
        raise subprocess.CalledProcessError(returncode, run.args)
    return sorted(p.name for p in folder.iterdir())
