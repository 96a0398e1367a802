"""Input checks shared by the public functions (internal)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .errors import ParameterError, ParameterTypeError, TimeGridError

__all__ = ["as_finite_array", "as_signals", "check_time_grid", "check_choice"]


def as_finite_array(
    value: object,
    name: str,
    *,
    ndim: int | None = None,
    shape: tuple[int | None, ...] | None = None,
    allow_nan: bool = False,
) -> np.ndarray:
    """Convert ``value`` to a float array and check it.

    Parameters
    ----------
    value : array_like
        The value to convert.
    name : str
        Parameter name used in error messages.
    ndim : int, optional
        Required number of dimensions.
    shape : tuple, optional
        Required shape; ``None`` entries match any length.
    allow_nan : bool
        Accept NaN (missing samples) but still refuse infinities.

    Returns
    -------
    numpy.ndarray
        A float64 array.
    """
    if isinstance(value, (str, bytes)):
        raise ParameterTypeError(f"{name} must be numeric array-like, got {type(value).__name__}")
    if getattr(getattr(value, "dtype", None), "kind", None) == "c":
        raise ParameterTypeError(f"{name} must be real, got complex values")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterTypeError(f"{name} must be numeric array-like: {exc}") from None
    if ndim is not None and arr.ndim != ndim:
        raise ParameterError(f"{name} must have {ndim} dimension(s), got shape {arr.shape}")
    if shape is not None:
        if arr.ndim != len(shape) or any(
            s is not None and s != a for s, a in zip(shape, arr.shape, strict=False)
        ):
            want = tuple("any" if s is None else s for s in shape)
            raise ParameterError(f"{name} must have shape {want}, got {arr.shape}")
    bad = np.isinf(arr) if allow_nan else ~np.isfinite(arr)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        what = "infinite" if allow_nan else "non-finite"
        raise ParameterError(
            f"{name} must be finite; found {what} value {float(arr[idx])!r} at index {idx}"
        )
    return arr


def check_time_grid(
    t: object, name: str = "t", *, min_samples: int = 2
) -> tuple[np.ndarray, float]:
    """Check that ``t`` is a uniformly sampled, increasing time vector in s.

    Returns
    -------
    t : numpy.ndarray
        The time vector as floats.
    dt : float
        The sampling interval in s.
    """
    t = as_finite_array(t, name, ndim=1)
    if t.size < min_samples:
        raise TimeGridError(f"{name} must have at least {min_samples} samples, got {t.size}")
    d = np.diff(t)
    if np.any(d <= 0):
        k = int(np.argmax(d <= 0))
        hint = ""
        if np.all(d >= 0) and np.median(d) > 0:  # repeated stamps, never decreasing
            hint = (
                f"; {int(np.sum(d == 0))} stamps repeat the one before: printed with too few "
                "decimals for the sampling rate? Write the time with more digits"
            )
        raise TimeGridError(
            f"{name} must be strictly increasing; {name}[{k + 1}] = {float(t[k + 1])!r} "
            f"follows {name}[{k}] = {float(t[k])!r}{hint}"
        )
    dt = (t[-1] - t[0]) / (t.size - 1)
    tol = 1e-6 * dt + 4 * np.finfo(float).eps * max(abs(t[0]), abs(t[-1]))
    dev = np.abs(d - dt)
    if np.any(dev > tol):
        k = int(np.argmax(dev))
        usual = float(np.median(d))
        ratio = float(d[k]) / usual
        hint = ""
        if ratio >= 1.5 and abs(ratio - round(ratio)) <= 1e-3 * ratio:  # whole samples left out
            hint = (
                f", {round(ratio)} times the usual {usual:.9g} s: rows left out? Keep a row "
                "for every sample and leave the missing values empty (NaN)"
            )
        raise TimeGridError(
            f"{name} must be uniformly sampled (mean interval {float(dt):.9g} s); interval {k} "
            f"is {float(d[k]):.9g} s{hint}"
        )
    return t, float(dt)


def check_choice(value: object, name: str, choices: Sequence[str]) -> str:
    """Check that ``value`` is one of ``choices``."""
    if not isinstance(value, str) or value not in choices:
        raise ParameterError(f"{name} must be one of {list(choices)}, got {value!r}")
    return value


def as_signals(
    value: object,
    name: str,
    *,
    rows: int | None = None,
    samples: int | None = None,
    allow_nan: bool = False,
) -> np.ndarray:
    """Signals as a float array of shape ``(rows, N)`` (one row per signal), or ``(N,)``.

    Parameters
    ----------
    value : array_like
        The samples.
    name : str
        Parameter name used in error messages.
    rows : int, optional
        Number of signals; ``None`` for one signal as a 1-D array.
    samples : int, optional
        Number of samples ``N`` (any when None).
    allow_nan : bool
        Accept NaN (missing samples) but still refuse infinities.

    Returns
    -------
    numpy.ndarray
        A float64 array of the checked shape.

    Raises
    ------
    ParameterError
        If the shape is wrong (the message says when the array looks transposed) or a
        value is not finite.
    """
    arr = as_finite_array(value, name, allow_nan=allow_nan)
    want = (samples,) if rows is None else (rows, samples)
    if arr.ndim != len(want) or any(
        w is not None and w != a for w, a in zip(want, arr.shape, strict=False)
    ):
        dims = ["N" if w is None else str(w) for w in want]
        text = f"({dims[0]},)" if len(dims) == 1 else f"({', '.join(dims)})"
        what = "one sample per time" if rows is None else "one row per signal, (n_signals, N)"
        hint = ""
        if rows is not None and arr.ndim == 2 and arr.shape[1] == rows and arr.shape[0] != rows:
            hint = "; it looks transposed"
        raise ParameterError(f"{name} must have shape {text} ({what}), got {arr.shape}{hint}")
    return arr
