"""Single-threaded BLAS for the many small matrix products of the fits (internal)."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

__all__ = ["single_thread_blas"]


@contextlib.contextmanager
def single_thread_blas() -> Iterator[None]:
    """Run BLAS on one thread inside the block.

    Threaded BLAS on 10 x 10 to 16 x 16 matrices (matrix exponentials, the propagator's
    products) is slower than one thread, several times so on a loaded machine.
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - threadpoolctl is optional
        yield
        return
    with threadpool_limits(limits=1, user_api="blas"):
        yield
