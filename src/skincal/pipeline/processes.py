"""Jobs spread over processes: each worker a fresh (spawned) interpreter with its share of the
cores, results yielded as they finish."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator


def share_of_threads(threads: int) -> None:
    """A worker's initializer: torch, OpenMP and BLAS use ``threads`` threads (read when they
    load, which is after this in a spawned worker)."""
    for name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[name] = str(threads)


def in_processes(function: Callable, items: Iterable, jobs: int | None = None) -> Iterator:
    """Yield ``(item, result, error)`` for every item of ``items`` as ``function(*item)``
    finishes: in this process with one job, else over ``jobs`` spawned processes (default:
    one per core, at most one per item). ``error`` is the exception a call raised (a worker
    that died included), else None; ``function`` must be importable (a module's top level)."""
    items = list(items)
    if not items:
        return
    jobs = min(jobs or os.cpu_count() or 1, len(items))
    if jobs == 1:
        for item in items:
            try:
                yield item, function(*item), None
            except Exception as exc:  # the caller decides what a failed item means
                yield item, None, exc
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    threads = max(1, (os.cpu_count() or 1) // jobs)
    # spawned, not forked: a fork would inherit this process's torch and OpenMP threads
    with ProcessPoolExecutor(
        jobs,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=share_of_threads,
        initargs=(threads,),
    ) as pool:
        futures = {pool.submit(function, *item): item for item in items}
        for future in as_completed(futures):
            try:
                yield futures[future], future.result(), None
            except Exception as exc:
                yield futures[future], None, exc
