"""Single-threaded BLAS for the many small matrix products of the hot loops (internal)."""

from __future__ import annotations

from threadpoolctl import ThreadpoolController

__all__ = ["single_thread_blas"]

_controller: ThreadpoolController | None = None


def single_thread_blas():  # noqa: ANN201 - a threadpoolctl context manager
    """Context limiting BLAS to one thread.

    The products of the recursion and the fits are small (10 x 10 to 16 x 16 matrices,
    against a few thousand columns at most); a threaded BLAS only adds synchronisation,
    which costs a factor of 2-5 on a busy machine.
    """
    global _controller
    if _controller is None:
        _controller = ThreadpoolController()
    return _controller.limit(limits=1, user_api="blas")
