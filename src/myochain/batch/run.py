"""Run steps over many recordings, on any :class:`concurrent.futures.Executor`."""

from __future__ import annotations

import concurrent.futures
import os
import time
import traceback
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..errors import ParameterError, ParameterTypeError
from ..io.mapping import RecordingMapping
from ..io.projection import MarkerMap
from ..io.recording import Recording, as_recording
from .result import BatchResult, TrialResult
from .steps import Step, check_step, resolve_step, step_name

__all__ = ["process_many", "run_trial", "Trial"]

Reader = Callable[[str], Recording]


@dataclass(frozen=True)
class Trial:
    """One unit of work: a recording (or a file to read) and the steps to run on it.

    Attributes
    ----------
    name : str
        The trial's name in the results.
    item : Recording or str
        The recording, or the path of the file to read in the worker.
    steps : tuple
        The steps (callables or names), resolved in the worker.
    markers : MarkerMap or None
        Marker map for TRC and C3D files.
    analog : dict or None
        Analog channel map for C3D files.
    reader : callable or None
        Reads ``item`` if it is a path (default :func:`~myochain.io.read_any`).
    mapping : RecordingMapping or None
        The study's mapping of TRC and C3D files (``markers`` and ``analog`` replace its
        entries).
    """

    name: str
    item: Recording | str
    steps: tuple[Step, ...]
    markers: MarkerMap | None = None
    analog: Mapping[str, str] | None = None
    reader: Reader | None = None
    mapping: RecordingMapping | None = None


def run_trial(trial: Trial) -> TrialResult:
    """Run the steps of one trial; a failure is caught and reported, never raised.

    Parameters
    ----------
    trial : Trial
        What to run.

    Returns
    -------
    TrialResult
        With ``ok`` False and the error (naming the step, or ``read``) on failure.
    """
    start = time.perf_counter()
    values: dict[str, Any] = {}
    source = _source(trial)
    stage = "read"
    try:
        if isinstance(trial.item, Recording):
            rec = trial.item
        elif trial.reader is not None:
            rec = trial.reader(trial.item)
        else:
            from ..io.readers import read_any

            rec = read_any(trial.item, trial.mapping, markers=trial.markers, analog=trial.analog)
        for step in trial.steps:
            stage = step_name(step)
            out = resolve_step(step)(rec)
            if (
                isinstance(out, tuple)
                and len(out) == 2
                and isinstance(out[0], Recording)
                and isinstance(out[1], Mapping)
            ):
                rec, out = out
            if isinstance(out, Recording):
                rec = out
            elif isinstance(out, Mapping):
                values.update({f"{stage}.{k}": v for k, v in out.items()})
            elif out is not None:
                raise ParameterTypeError(
                    f"step {stage!r} returned {type(out).__name__}; "
                    "expected a mapping, a Recording, (Recording, mapping) or None"
                )
    except Exception as exc:  # one trial's failure must not stop the others
        return TrialResult(
            trial.name,
            False,
            values,
            error=f"{stage}: {type(exc).__name__}: {exc}",
            traceback=traceback.format_exc(),
            seconds=time.perf_counter() - start,
            source=source,
        )
    return TrialResult(trial.name, True, values, seconds=time.perf_counter() - start, source=source)


def _names(items: Sequence[Recording | str], names: Sequence[str] | None) -> list[str]:
    if names is not None:
        names = [str(n) for n in names]
        if len(names) != len(items):
            raise ParameterError(f"names has {len(names)} entries for {len(items)} recording(s)")
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise ParameterError(f"names must be unique; repeated: {dupes}")
        return names
    full = []
    for i, item in enumerate(items):
        src = item if isinstance(item, str) else item.source
        full.append(src if src else f"trial{i}")
    stems = [os.path.splitext(os.path.basename(s))[0] for s in full]
    out = [s if stems.count(s) == 1 else f for s, f in zip(stems, full, strict=True)]
    # Still repeated (the same file twice, or unnamed recordings): number them.
    return [n if out.count(n) == 1 else f"{n}[{i}]" for i, n in enumerate(out)]


def process_many(
    recordings: Iterable[Recording | Mapping[str, Any] | str | os.PathLike[str]],
    steps: Sequence[Step],
    executor: concurrent.futures.Executor | None = None,
    *,
    names: Sequence[str] | None = None,
    markers: MarkerMap | None = None,
    analog: Mapping[str, str] | None = None,
    reader: Reader | None = None,
    progress: Callable[[TrialResult, int, int], None] | None = None,
    mapping: RecordingMapping | Mapping[str, Any] | str | os.PathLike[str] | None = None,
) -> BatchResult:
    """Run the same steps on many recordings, serially or on any executor.

    Parameters
    ----------
    recordings : iterable of Recording, mapping, DataFrame or path-like
        Recordings (a :class:`Recording`, or a mapping of arrays or a pandas DataFrame
        with a ``t`` column in s), or files (CSV, TRC, C3D) that are read where the trial
        runs (so that only file names travel to the workers).
    steps : sequence of callable or str
        Steps run in order on each recording (see :mod:`myochain.batch.steps`): picklable
        callables, names of :data:`~myochain.batch.steps.BUILTIN_STEPS` such as
        ``"summary"``, or ``"package.module:function"``.
    executor : concurrent.futures.Executor, optional
        Where to run the trials: None runs them here, one after the other; a
        :class:`~concurrent.futures.ProcessPoolExecutor` uses the local cores; Dask's
        ``distributed.Client(...).get_executor()`` or any other
        :class:`~concurrent.futures.Executor` scales out without new code.
    names : sequence of str, optional
        Trial names (default: file stems, made unique).
    markers : MarkerMap, optional
        Marker map for TRC and C3D files.
    analog : mapping of str to str, optional
        Analog channel map for C3D files, e.g. ``{"P_ext": "Force"}``.
    reader : callable, optional
        A picklable function ``path -> Recording`` that replaces
        :func:`~myochain.io.read_any`.
    progress : callable, optional
        Called as ``progress(trial_result, done, total)`` as each trial finishes.
    mapping : RecordingMapping, dict or path-like, optional
        The study's mapping of TRC and C3D files (which markers are ``x0..x4``, which
        channels ``P_ext`` and ``emg1..emg3``, their scales), used for every trial;
        ``markers`` and ``analog`` replace its entries. See
        :class:`~myochain.io.mapping.RecordingMapping`.

    Returns
    -------
    BatchResult
        One :class:`TrialResult` per recording, in the order given; a failed trial
        (unreadable file, step error, lost worker) is reported by name and does not stop
        the others.

    Examples
    --------
    >>> from concurrent.futures import ProcessPoolExecutor
    >>> with ProcessPoolExecutor(2) as pool:  # doctest: +SKIP
    ...     result = process_many(paths, ["summary", "simulate"], pool)
    >>> result.to_pandas()  # doctest: +SKIP
    """
    if isinstance(recordings, (str, os.PathLike, Recording)) or hasattr(recordings, "keys"):
        raise ParameterTypeError(
            "recordings must be an iterable of recordings or paths, not a single one "
            "(a mapping or DataFrame is one recording: pass [recording])"
        )
    if not isinstance(recordings, Iterable) or isinstance(recordings, bytes):
        raise ParameterTypeError(
            "recordings must be an iterable of recordings or paths, got "
            f"{type(recordings).__name__}"
        )
    items: list[Recording | str] = []
    for i, r in enumerate(recordings):
        if isinstance(r, (str, os.PathLike)):
            items.append(os.fspath(r))
            continue
        try:
            items.append(as_recording(r, f"recordings[{i}]"))
        except TypeError:
            raise ParameterTypeError(
                f"recordings[{i}] must be a Recording, a mapping of arrays or a DataFrame "
                f"(with a 't' column in s), or a path, got {type(r).__name__}"
            ) from None
    if isinstance(steps, (str, bytes)) or not isinstance(steps, Sequence):
        raise ParameterTypeError("steps must be a sequence of steps, e.g. ['summary']")
    if not steps:
        raise ParameterError("steps must name at least one step")
    checked = tuple(check_step(s, i) for i, s in enumerate(steps))
    if executor is not None and not callable(getattr(executor, "submit", None)):
        raise ParameterTypeError(
            f"executor must be a concurrent.futures.Executor, got {type(executor).__name__}"
        )
    trial_names = _names(items, names)
    study = None if mapping is None else RecordingMapping.coerce(mapping)
    trials = [
        Trial(n, item, checked, markers, dict(analog) if analog else None, reader, study)
        for n, item in zip(trial_names, items, strict=True)
    ]
    total = len(trials)
    results: list[TrialResult | None] = [None] * total
    if executor is None:
        for i, trial in enumerate(trials):
            results[i] = run_trial(trial)
            if progress is not None:
                progress(results[i], i + 1, total)  # type: ignore[arg-type]
    else:
        futures: dict[concurrent.futures.Future, int] = {}
        for i, trial in enumerate(trials):
            try:
                futures[executor.submit(run_trial, trial)] = i
            except Exception as exc:  # e.g. the trial cannot be pickled
                results[i] = _lost(trial, exc)
        done = sum(r is not None for r in results)
        for fut in concurrent.futures.as_completed(futures):
            i = futures[fut]
            try:
                results[i] = fut.result()
            except Exception as exc:  # the worker died or the result did not come back
                results[i] = _lost(trials[i], exc)
            done += 1
            if progress is not None:
                progress(results[i], done, total)  # type: ignore[arg-type]
    return BatchResult([r for r in results if r is not None], [step_name(s) for s in checked])


def _source(trial: Trial) -> str | None:
    return trial.item if isinstance(trial.item, str) else trial.item.source


def _lost(trial: Trial, exc: BaseException) -> TrialResult:
    return TrialResult(
        trial.name,
        False,
        error=f"executor: {type(exc).__name__}: {exc}",
        traceback="".join(traceback.format_exception(exc)),
        source=_source(trial),
    )
