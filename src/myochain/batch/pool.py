"""The local process pool of ``myochain batch --jobs N``.

Two things make a naive pool slower than one process on a small machine, and the pool
avoids both:

* **BLAS threads.** numpy's OpenBLAS starts one thread per core in every process, so N
  workers run N x cores threads on the cores, which fight (OpenBLAS threads spin while
  they wait). The matrices of myochain are small (10 x 10 to 16 x 16): one BLAS thread
  per worker is the fastest, and the workers are limited to it before they import numpy
  (environment) and again after (threadpoolctl).
* **Start-up.** A worker started with ``spawn`` is a fresh interpreter that imports
  pandas, scipy and the steps' modules (1.5-2 s of CPU) before its first trial, each
  worker again. With the ``forkserver`` method (Linux, macOS) these imports are made
  once, in the server, and every worker is forked from it ready to run: N workers cost
  one import instead of N, which is what counts when the cores are shared. The server
  runs no threads, so forking it is safe (forking a process that runs threads, such as
  progress bars or BLAS, can deadlock).

The calling process waits while the workers run; :func:`~myochain.batch.process_many`
can let it run trials too (``work_here``), which pays where trials are short next to a
worker's start-up and the caller has already imported what they need.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor

__all__ = ["local_pool", "start_method", "BLAS_ENV"]

#: Environment of the workers: one thread for every BLAS and OpenMP runtime.
BLAS_ENV = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "BLIS_NUM_THREADS": "1",
    "VECLIB_MAXIMUM_THREADS": "1",
    "NUMEXPR_NUM_THREADS": "1",
}


def _init_worker() -> None:
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)


@contextlib.contextmanager
def _environment(values: dict[str, str]) -> Iterator[None]:
    saved = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def start_method() -> str:
    """The start method of the workers: ``forkserver`` where the system has it, else
    ``spawn``.

    Returns
    -------
    str
        ``"forkserver"`` (Linux, macOS) or ``"spawn"`` (Windows).
    """
    return "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"


@contextlib.contextmanager
def local_pool(
    jobs: int, preload: Sequence[str] = (), method: str | None = None
) -> Iterator[ProcessPoolExecutor]:
    """A pool of ``jobs`` worker processes, each with one BLAS thread.

    Parameters
    ----------
    jobs : int
        Number of worker processes.
    preload : sequence of str
        Modules the workers will need (those of the steps): with the ``forkserver``
        method they are imported once, in the server the workers are forked from, instead
        of once in every worker.
    method : {"forkserver", "spawn"}, optional
        Start method (default :func:`start_method`).

    Yields
    ------
    concurrent.futures.ProcessPoolExecutor
        Its workers start clean: from a fresh interpreter (``spawn``) or forked from a
        server process that runs no threads (``forkserver``), as forking a process that
        runs threads (progress bars, BLAS) can deadlock.
    """
    ctx = multiprocessing.get_context(method or start_method())
    if ctx.get_start_method() == "forkserver":
        # The server imports these (with the environment below) when it starts; a server
        # already running keeps what it has (the workers then import the rest).
        ctx.set_forkserver_preload(["myochain.batch.pool", *preload])
    with _environment(BLAS_ENV):  # read by the workers' BLAS when they load numpy
        pool = ProcessPoolExecutor(jobs, mp_context=ctx, initializer=_init_worker)
        # Start every worker now, while the environment holds.
        for f in [pool.submit(int) for _ in range(jobs)]:
            f.result()
    with pool:
        yield pool
