"""JSON for parameters and analysis results.

Parameters follow DESIGN.md section 7: ``{"K": [5], "L": [5], "m": [5]}`` in SI (with any
extra fields kept). Analysis results (poles, residues, tables) are written with
:func:`write_json`, which turns numpy arrays into lists, complex numbers into
``{"real": ..., "imag": ...}`` objects, dataclasses and objects with ``to_dict()`` into
objects; :func:`read_json` reverses the complex encoding. Non-finite floats are written
as ``NaN``, ``Infinity`` and ``-Infinity`` (as Python's :mod:`json` and JavaScript read
them), so nothing is dropped.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..errors import ParameterError, RecordingError
from ..parameters import MuscleParameters
from .atomic import atomic_write_text

__all__ = ["to_jsonable", "write_json", "read_json", "read_parameters"]

_COMPLEX_KEYS = frozenset({"real", "imag"})


def _complex(value: np.ndarray | complex) -> dict[str, Any]:
    arr = np.asarray(value)
    return {"real": arr.real.tolist(), "imag": arr.imag.tolist()}


def to_jsonable(obj: Any) -> Any:
    """Convert ``obj`` to plain JSON types (dict, list, str, float, int, bool, None).

    Parameters
    ----------
    obj : object
        A :class:`~myochain.MuscleParameters`, a mapping, sequence, numpy array or
        scalar, a dataclass, an object with ``to_dict()``, or a path.

    Returns
    -------
    object
        The same content in JSON types; complex values become ``{"real", "imag"}``.

    Raises
    ------
    TypeError
        If some part of ``obj`` has no JSON form; the message gives its path in ``obj``.
    """
    return _convert(obj, "obj")


def _convert(obj: Any, where: str) -> Any:
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, (int, float)) and not isinstance(obj, np.generic):
        return obj
    if isinstance(obj, complex):
        return _complex(obj)
    if isinstance(obj, (np.ndarray, np.generic)):
        if np.iscomplexobj(obj):
            return _complex(obj)
        if obj.dtype.kind in "biuf":
            return obj.tolist()
        if obj.dtype.kind in "UO":
            return [_convert(v, f"{where}[{i}]") for i, v in enumerate(np.asarray(obj).ravel())]
        raise TypeError(f"{where}: numpy dtype {obj.dtype} has no JSON form")
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if isinstance(obj, MuscleParameters) or (
        hasattr(obj, "to_dict") and callable(obj.to_dict) and not isinstance(obj, type)
    ):
        return _convert(obj.to_dict(), where)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {
            f.name: _convert(getattr(obj, f.name), f"{where}.{f.name}")
            for f in dataclasses.fields(obj)
        }
    if isinstance(obj, Mapping):
        out = {}
        for key, value in obj.items():
            if not isinstance(key, str):
                raise TypeError(f"{where}: JSON object keys must be str, got {key!r}")
            out[key] = _convert(value, f"{where}[{key!r}]")
        return out
    if isinstance(obj, (list, tuple)):
        return [_convert(v, f"{where}[{i}]") for i, v in enumerate(obj)]
    raise TypeError(f"{where}: {type(obj).__name__} has no JSON form")


def write_json(path: str | os.PathLike[str], obj: Any, *, indent: int = 2) -> None:
    """Write parameters or analysis results as JSON, completely or not at all.

    Parameters
    ----------
    path : path-like
        Output file.
    obj : object
        Anything :func:`to_jsonable` accepts, e.g. :class:`~myochain.MuscleParameters`
        or a dict of poles and residues.
    indent : int
        Indentation of the JSON text.
    """
    text = json.dumps(to_jsonable(obj), indent=indent, allow_nan=True)
    atomic_write_text(path, text + "\n")


def _decode(obj: Any) -> Any:
    if isinstance(obj, dict):
        if set(obj) == _COMPLEX_KEYS:
            re, im = np.asarray(obj["real"], dtype=float), np.asarray(obj["imag"], dtype=float)
            if re.shape == im.shape:
                value = re + 1j * im
                return complex(value) if value.ndim == 0 else value
        return {k: _decode(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_decode(v) for v in obj]
    return obj


def read_json(path: str | os.PathLike[str]) -> Any:
    """Read JSON written by :func:`write_json` (or any JSON).

    Parameters
    ----------
    path : path-like
        The file.

    Returns
    -------
    object
        Plain JSON types, except that ``{"real": ..., "imag": ...}`` objects become
        complex numbers (scalars) or complex numpy arrays.

    Raises
    ------
    RecordingError
        If the file is not valid JSON; the message gives line and column.
    """
    where = os.fspath(path)
    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise RecordingError(
            f"{where}, line {exc.lineno}, column {exc.colno}: not valid JSON: {exc.msg}"
        ) from None
    return _decode(data)


def read_parameters(path: str | os.PathLike[str]) -> MuscleParameters:
    """Read muscle parameters ``{"K": [5], "L": [5], "m": [5]}`` (SI) from JSON.

    Parameters
    ----------
    path : path-like
        The file; fields other than ``K``, ``L`` and ``m`` are kept in
        :attr:`MuscleParameters.extra`.

    Returns
    -------
    MuscleParameters

    Raises
    ------
    ParameterError
        If the file is not valid JSON or a coefficient is missing or invalid.
    """
    try:
        data = read_json(path)
    except RecordingError as exc:
        raise ParameterError(str(exc)) from None
    return MuscleParameters.from_dict(data, source=os.fspath(path))
