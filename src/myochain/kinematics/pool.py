"""Independent pieces of work (markers, halves of a record) shared among threads.

The fits of :mod:`myochain.kinematics` are numpy and LAPACK calls on whole records,
which release the GIL, so threads overlap on several cores without copying the data to
other processes. BLAS is held to one thread meanwhile, so that the threads do not
oversubscribe the cores, and a map inside a map runs in its caller's thread. Pieces on
records shorter than :data:`MIN_SAMPLES` run in the caller's thread too: their numpy
calls are short, the GIL changes hands between them at every call, and two threads were
slower than one on 1e4 samples (0.7 times the speed). The banded Cholesky factorisation
of the adaptive model holds the GIL (about a tenth of its solve), and so do numpy's
stacked products of small matrices (``matmul`` on ``(N, 4, 4)`` arrays calls BLAS once
per matrix: in two threads they ran 2-5 times slower than in one), which is why the
adaptive solve multiplies its blocks elementwise over the samples. Each piece is computed
alone, in the same order of operations: the results do not depend on the threads.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

from .._blas import single_thread_blas

__all__ = ["map_threads", "cores", "MIN_SAMPLES"]

#: Shortest record (samples) whose pieces are shared among threads.
MIN_SAMPLES = 30_000

_T = TypeVar("_T")
_inside = threading.local()


def cores() -> int:
    """Number of cores this process may run on.

    Returns
    -------
    int
    """
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        return os.cpu_count() or 1


def map_threads(fn: Callable[[int], _T], n: int, samples: int) -> list[_T]:
    """``[fn(0), ..., fn(n - 1)]``, in up to :func:`cores` threads.

    Parameters
    ----------
    fn : callable
        ``fn(i)`` for ``i`` in ``range(n)``; independent of each other.
    n : int
        Number of pieces.
    samples : int
        Length of the record of each piece (in the caller's thread below
        :data:`MIN_SAMPLES`).

    Returns
    -------
    list
        The results in the order of ``i``.
    """
    workers = min(n, cores())
    if workers <= 1 or samples < MIN_SAMPLES or getattr(_inside, "active", False):
        return [fn(i) for i in range(n)]

    def run(i: int) -> _T:
        _inside.active = True
        return fn(i)

    with single_thread_blas(), ThreadPoolExecutor(workers) as pool:
        return list(pool.map(run, range(n)))
