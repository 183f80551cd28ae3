"""Where work runs: each search worker's share of the CPU cores and its device, and torch's
threads for a piece of work.

:mod:`classifiers.workers` starts the workers on what these functions choose, and
:mod:`classifiers.estimate` reckons the wall time of a run from the same shares.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

import torch


def available_cores() -> int:
    """CPU cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def threads_per_worker(workers: int, cores: int | None = None) -> int:
    """Torch threads of each of ``workers`` processes so that together they use each core once."""
    if workers < 1:
        raise ValueError(f"need at least one worker, got {workers}")
    return max(1, (cores or available_cores()) // workers)


def worker_device(requested: str, index: int, n_cuda: int) -> str:
    """The device of worker ``index``: with several CUDA devices, one each, round-robin.

    :param requested: ``auto`` (CUDA when any is visible, else the CPU), ``cpu``, ``cuda``
        (every visible CUDA device, round-robin) or one device such as ``cuda:1``.
    :param index: the worker's index on this machine.
    :param n_cuda: CUDA devices visible (``torch.cuda.device_count()``).
    :raises ValueError: for ``cuda`` without a visible CUDA device, or an unknown name.
    """
    if requested == "cpu":
        return "cpu"
    if requested == "auto":
        return f"cuda:{index % n_cuda}" if n_cuda else "cpu"
    if requested == "cuda":
        if not n_cuda:
            raise ValueError("--device cuda: no CUDA device is visible to this process")
        return f"cuda:{index % n_cuda}"
    if requested.startswith("cuda:") and requested[5:].isdigit():
        if int(requested[5:]) >= n_cuda:
            raise ValueError(f"--device {requested}: {n_cuda} CUDA device(s) visible")
        return requested
    raise ValueError(f"unknown device {requested!r}: expected auto, cpu, cuda or cuda:N")


@contextmanager
def torch_threads(threads: int) -> Iterator[None]:
    """Run the block with ``threads`` torch (intra-op) threads, then restore the previous number.

    :param threads: at least 1. Small networks run faster on one: the forward of a few
        dozen rows costs less than waking a second thread, and on a busy machine far less.
    """
    if threads < 1:
        raise ValueError(f"need at least one thread, got {threads}")
    saved = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(saved)
