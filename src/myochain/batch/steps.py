"""Built-in batch steps and how step names are resolved.

A step is a picklable callable taking a :class:`~myochain.io.Recording`. It returns a
mapping of named results (numbers, strings, booleans; SI units), a new
:class:`~myochain.io.Recording` that replaces the input for the following steps, a pair
``(recording, mapping)`` of both, or None.
A step is given as the callable itself (a module-level function or a
:func:`functools.partial` of one, so that it can be sent to other processes or machines),
as the name of a built-in step (:data:`BUILTIN_STEPS`), or as ``"package.module:function"``;
a pair ``(name, step)`` files the results under ``name``.
Names are resolved where the step runs, so a worker imports only what it uses.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

import numpy as np

from ..errors import ParameterError, ParameterTypeError
from ..io.recording import Recording
from ..signals import INPUTS, POSITIONS
from .builtin import BUILTIN_STEPS

__all__ = [
    "BUILTIN_STEPS",
    "Step",
    "resolve_step",
    "step_name",
    "summary",
    "simulate_check",
]

#: A step: the callable, a built-in name, ``"module:function"``, or a pair ``(name, step)``
#: that files the step's results under ``name``.
Step = Callable[[Recording], Any] | str | tuple[str, Any]


def step_name(step: Step) -> str:
    """The name a step's results are filed under.

    Parameters
    ----------
    step : callable, str or (str, step)
        A step.

    Returns
    -------
    str
        The name of a ``(name, step)`` pair, a built-in step's name, the function part of
        ``"module:function"``, or the callable's ``__name__`` (that of the wrapped function
        for a partial).
    """
    if isinstance(step, tuple):
        return step[0]
    if isinstance(step, str):
        return step.rpartition(":")[2] if step not in BUILTIN_STEPS else step
    func = getattr(step, "func", step)  # functools.partial
    return getattr(func, "__name__", type(func).__name__)


def check_step(step: object, index: int) -> Step:
    """Check (without importing anything) that ``step`` can be resolved later.

    Parameters
    ----------
    step : object
        The step as given.
    index : int
        Its position in the list of steps, for the error message.

    Returns
    -------
    callable or str
        ``step`` itself.
    """
    if isinstance(step, tuple):
        if len(step) != 2 or not isinstance(step[0], str) or not step[0]:
            raise ParameterError(
                f"steps[{index}] must be a step or a pair (name, step), got {step!r}"
            )
        return (step[0], check_step(step[1], index))  # type: ignore[return-value]
    if isinstance(step, str):
        if step in BUILTIN_STEPS:
            return step
        module, sep, func = step.partition(":")
        if sep and module and func:
            return step
        raise ParameterError(
            f"steps[{index}] = {step!r} is neither a built-in step {sorted(BUILTIN_STEPS)} "
            "nor 'package.module:function'"
        )
    if callable(step):
        return step  # type: ignore[return-value]
    raise ParameterTypeError(
        f"steps[{index}] must be a callable or a step name, got {type(step).__name__}"
    )


def resolve_step(step: Step) -> Callable[[Recording], Any]:
    """The callable of a step (imports the module of a named step).

    Parameters
    ----------
    step : callable, str or (str, step)
        A callable (returned as is), a built-in name, ``"module:function"``, or a named
        pair.

    Returns
    -------
    callable
        The step's function.

    Raises
    ------
    ParameterError
        If a named step cannot be imported.
    """
    if isinstance(step, tuple):
        return resolve_step(step[1])
    if not isinstance(step, str):
        return step
    spec = BUILTIN_STEPS.get(step, step)
    module, _, func = spec.partition(":")
    try:
        return getattr(importlib.import_module(module), func)
    except (ImportError, AttributeError) as exc:
        raise ParameterError(f"step {step!r} ({spec}) cannot be loaded: {exc}") from None


def _finite(reduce: Callable[[np.ndarray], Any], values: np.ndarray) -> float:
    """``reduce`` over the finite samples (NaN if there are none)."""
    ok = np.isfinite(values)
    return float(reduce(values[ok])) if ok.any() else float("nan")


def summary(rec: Recording) -> dict[str, Any]:
    """Size, rate and signal ranges of a recording.

    Parameters
    ----------
    rec : Recording
        Any recording.

    Returns
    -------
    dict
        ``n_samples``; ``duration`` (s); ``rate`` (Hz, NaN if the grid is not uniform);
        ``missing`` (fraction of NaN samples in ``x0..x4``, NaN without markers);
        ``P_ext_max`` (N); ``x<k>_min`` (m) for the markers present; ``n_emg``.
    """
    t = rec.t
    out: dict[str, Any] = {"n_samples": int(t.size), "duration": float(t[-1] - t[0])}
    d = np.diff(t)
    uniform = d.size > 0 and np.all(d > 0) and np.ptp(d) <= 1e-6 * np.mean(d)
    out["rate"] = float((t.size - 1) / (t[-1] - t[0])) if uniform else float("nan")
    present = [n for n in POSITIONS if n in rec]
    out["missing"] = (
        float(np.mean([np.isnan(rec[n]).mean() for n in present])) if present else float("nan")
    )
    out["P_ext_max"] = _finite(np.max, rec["P_ext"]) if "P_ext" in rec else float("nan")
    for n in present:
        out[f"{n}_min"] = _finite(np.min, rec[n])
    out["n_emg"] = len(rec.emg)
    return out


def simulate_check(rec: Recording, params: Any = None, hold: str = "zoh") -> dict[str, Any]:
    """Simulate the model with the recording's inputs; compare it with the markers and
    check the admissible state.

    Parameters
    ----------
    rec : Recording
        Needs ``t`` (uniform, s) and ``P_ext`` (N); internal-force columns ``P11..P32``
        (or ``P1..P3``) are used when present, else zero.
    params : MuscleParameters, optional
        The paper's parameters by default (use :func:`functools.partial` to set them).
    hold : {"zoh", "foh"}
        Input hold of the simulation.

    Returns
    -------
    dict
        ``admissible`` (bool), ``violations`` (count of spans outside the default bounds
        of :func:`~myochain.check_admissible`), and ``rms_x<k>`` (m), the RMS difference
        between simulated and recorded ``x<k>`` over the samples present, for the markers
        the recording has.
    """
    from ..admissible import check_admissible
    from ..model import Muscle
    from ..simulation import INPUT_ALIASES, simulate

    rec.require(["P_ext"])
    names = [n for n in rec.columns if n in INPUTS or n in INPUT_ALIASES]
    result = simulate(Muscle(params), rec.t, {n: rec[n] for n in names}, hold=hold)  # type: ignore[arg-type]
    report = check_admissible(result)
    out: dict[str, Any] = {"admissible": report.admissible, "violations": len(report.violations)}
    for n in POSITIONS:
        if n in rec:
            out[f"rms_{n}"] = float(np.sqrt(_finite(np.mean, (result[n] - rec[n]) ** 2)))
    return out
