"""JSON for parameters and analysis results.

Parameters are ``{"K": [5], "L": [5], "m": [5]}`` in SI (with any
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

from .._text import decode_utf8
from ..errors import ParameterError, ParameterTypeError, RecordingError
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
        raise ParameterTypeError(f"{where}: numpy dtype {obj.dtype} has no JSON form")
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
                raise ParameterTypeError(f"{where}: JSON object keys must be str, got {key!r}")
            out[key] = _convert(value, f"{where}[{key!r}]")
        return out
    if isinstance(obj, (list, tuple)):
        return [_convert(v, f"{where}[{i}]") for i, v in enumerate(obj)]
    raise ParameterTypeError(f"{where}: {type(obj).__name__} has no JSON form")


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


def _is_number(value: Any) -> bool:
    """True for a JSON number or a (nested) list of JSON numbers."""
    if isinstance(value, list):
        return all(_is_number(v) for v in value)
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _decode(obj: Any, where: str = "JSON", field: str = "") -> Any:
    if isinstance(obj, dict):
        if set(obj) == _COMPLEX_KEYS:
            for part in ("real", "imag"):
                if not _is_number(obj[part]):
                    raise RecordingError(
                        f"{where}, field {field}[{part!r}]: a complex value needs numbers (or "
                        f"lists of "
                        f"numbers), got {json.dumps(obj[part])[:60]}"
                    )
            try:
                re, im = np.asarray(obj["real"], dtype=float), np.asarray(obj["imag"], dtype=float)
            except (ValueError, OverflowError):
                raise RecordingError(
                    f"{where}, field {field or '(top level)'}: the real and imag parts of a "
                    "complex value are ragged lists or out of the float range"
                ) from None
            if re.shape == im.shape:
                value = re + 1j * im
                return complex(value) if value.ndim == 0 else value
        # Plain loops, not comprehensions: one stack frame per nesting level.
        out: dict[str, Any] = {}
        for k, v in obj.items():
            out[k] = _decode(v, where, f"{field}[{k!r}]") if isinstance(v, (dict, list)) else v
        return out
    if isinstance(obj, list):
        items = []
        for i, v in enumerate(obj):
            items.append(_decode(v, where, f"{field}[{i}]") if isinstance(v, (dict, list)) else v)
        return items
    return obj


def read_json(path: str | os.PathLike[str]) -> Any:
    """Read JSON written by :func:`write_json` (or any JSON).

    Parameters
    ----------
    path : path-like
        The JSON file to read (UTF-8).

    Returns
    -------
    object
        Plain JSON types, except that ``{"real": ..., "imag": ...}`` objects become
        complex numbers (scalars) or complex numpy arrays.

    Raises
    ------
    RecordingError
        If the file is not UTF-8 text (the message gives the byte), not valid JSON (line
        and column), nested too deeply to read, or has a ``{"real", "imag"}`` object whose
        parts are not numbers (the field); the message names the file.
    """
    where = os.fspath(path)
    with open(path, "rb") as fh:
        raw = fh.read()
    text = decode_utf8(raw, where, RecordingError, "JSON")
    try:
        data = json.loads(text)
        return _decode(data, where)
    except json.JSONDecodeError as exc:
        raise RecordingError(
            f"{where}, line {exc.lineno}, column {exc.colno}: not valid JSON: {exc.msg}"
        ) from None
    except RecursionError:
        raise RecordingError(f"{where}: JSON nested too deeply to read") from None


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
