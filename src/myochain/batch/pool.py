"""The local process pool of ``myochain batch --jobs N``.

Two things make a naive pool slower than one process on a small machine, and the pool
avoids both:

* **BLAS threads.** numpy's OpenBLAS starts one thread per core in every process, so N
  workers run N x cores threads on the cores, which fight (OpenBLAS threads spin while
  they wait). The matrices of myochain are small (10 x 10 to 16 x 16): one BLAS thread
  per worker is the fastest, and the workers are limited to it before they import numpy
  (environment) and again after (threadpoolctl).
* **Start-up.** A spawned worker starts a fresh interpreter and imports the capabilities
  (scipy, python-control) before its first trial; the workers do so at the same time,
  while the first trials are submitted, and each then runs many trials.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor

__all__ = ["local_pool", "BLAS_ENV"]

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


@contextlib.contextmanager
def local_pool(jobs: int) -> Iterator[ProcessPoolExecutor]:
    """A pool of ``jobs`` worker processes, each with one BLAS thread.

    Parameters
    ----------
    jobs : int
        Number of worker processes.

    Yields
    ------
    concurrent.futures.ProcessPoolExecutor
        Started with the ``spawn`` method: a worker starts clean, as forking a process
        that runs threads (progress bars, BLAS) can deadlock.
    """
    ctx = multiprocessing.get_context("spawn")
    with _environment(BLAS_ENV):  # read by the workers' BLAS when they load numpy
        pool = ProcessPoolExecutor(jobs, mp_context=ctx, initializer=_init_worker)
        # Start every worker now, while the environment holds.
        for f in [pool.submit(int) for _ in range(jobs)]:
            f.result()
    with pool:
        yield pool
