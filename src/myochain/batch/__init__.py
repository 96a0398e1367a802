"""Batch processing: the same steps on thousands of recordings, on any executor.

:func:`process_many` runs a list of steps on each recording and gathers a
:class:`BatchResult` (``.to_pandas()``). It runs serially, on a
:class:`concurrent.futures.ProcessPoolExecutor`, or on any other
:class:`concurrent.futures.Executor`, such as Dask's ``Client.get_executor()``.
"""

from __future__ import annotations

from .._lazy import lazy_exports

#: Exported name -> module that defines it (imported on first use; one name a line).
_EXPORTS = {
    "BatchResult": ".result",
    "BUILTIN_STEPS": ".steps",
    "identify": ".pipeline",
    "invert_forces": ".pipeline",
    "process_many": ".run",
    "resolve_step": ".steps",
    "run_trial": ".run",
    "simulate_check": ".steps",
    "smooth": ".pipeline",
    "Step": ".steps",
    "step_name": ".steps",
    "summary": ".steps",
    "Trial": ".run",
    "TrialResult": ".result",
}

__all__ = [
    "BUILTIN_STEPS",
    "BatchResult",
    "Step",
    "Trial",
    "TrialResult",
    "identify",
    "invert_forces",
    "process_many",
    "resolve_step",
    "run_trial",
    "simulate_check",
    "smooth",
    "step_name",
    "summary",
]

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
