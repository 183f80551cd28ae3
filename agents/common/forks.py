"""Independent trainings side by side, each in a forked child that writes its result to disk.

A forked child starts from the parent's memory, so the episodes and beliefs a training reads
are not copied or pickled, and it inherits the parent's MKL mode
(:func:`classifiers.numerics.compatible_mkl`): a training gives the same model in a child as
in the parent (tested). A child computes with one torch thread: OpenMP's worker threads do not
survive a fork, and a parallel region of the parent's width (MKL's QR in a network's
orthogonal initialisation, or the binning of scikit-learn's gradient boosting when it was
imported before torch) waits for them for ever. Where ``fork`` is not a start
method (Windows), or for one job or process, the jobs run one after the other in this process.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Mapping
from multiprocessing.connection import wait

import torch
from threadpoolctl import threadpool_limits

from classifiers.placement import available_cores


def side_by_side(jobs: Mapping[str, Callable[[], None]], processes: int | None = None) -> None:
    """Run every job, at most ``processes`` at once; return when all are done.

    :param jobs: name -> a function that writes its result where the parent will read it.
    :param processes: children at once (None: the cores this process may use).
    :raises RuntimeError: naming the jobs whose child failed (its traceback is on stderr),
        once every job has ended; run in this process (one job or process, no ``fork``), the
        first failing job's own exception, the jobs after it not run.
    """
    processes = min(len(jobs), processes or available_cores())
    if processes <= 1 or "fork" not in multiprocessing.get_all_start_methods():
        for job in jobs.values():
            job()
        return
    context = multiprocessing.get_context("fork")
    waiting, running, failed = list(jobs.items()), {}, []
    while waiting or running:
        while waiting and len(running) < processes:
            name, job = waiting.pop(0)
            child = context.Process(target=_one_thread, args=(job,), name=name)
            child.start()
            running[child.sentinel] = child
        for sentinel in wait(list(running)):
            child = running.pop(sentinel)
            child.join()
            if child.exitcode != 0:
                failed.append(f"{child.name} (exit code {child.exitcode})")
    if failed:
        raise RuntimeError(f"training failed in a child process: {', '.join(failed)}")


def _one_thread(job: Callable[[], None]) -> None:
    # OpenMP's threads stayed in the parent (module docstring). torch's setting reaches its own
    # OpenMP only; scikit-learn may read the width from the copy of OpenMP it ships with.
    torch.set_num_threads(1)
    threadpool_limits(1)
    job()
