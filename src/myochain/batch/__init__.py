"""Batch processing: the same steps on thousands of recordings, on any executor.

:func:`process_many` runs a list of steps on each recording and gathers a
:class:`BatchResult` (``.to_pandas()``). It runs serially, on a
:class:`concurrent.futures.ProcessPoolExecutor`, or on any other
:class:`concurrent.futures.Executor`, such as Dask's ``Client.get_executor()``.
"""

from .pipeline import identify, invert_forces, smooth
from .result import BatchResult, TrialResult
from .run import Trial, process_many, run_trial
from .steps import BUILTIN_STEPS, Step, resolve_step, simulate_check, step_name, summary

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
