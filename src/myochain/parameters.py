"""Stiffness, damping and mass coefficients of the five-part muscle.

The five parts are, from insertion to origin: tendon I, belly parts II, III, IV and
tendon V (paper, section 2). Values are SI: K in N/m, L in N s/m, m in kg.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._text import decode_utf8
from .errors import ParameterError, ParameterTypeError

__all__ = ["MuscleParameters", "N_PARTS", "PART_NAMES"]

#: Number of parts (and of lumped masses) of the muscle model.
N_PARTS = 5
#: Names of the parts, from the insertion to the origin.
PART_NAMES = ("tendon I", "belly II", "belly III", "belly IV", "tendon V")

_UNITS = {"K": "N/m", "L": "N s/m", "m": "kg"}


def _coefficients(value: object, name: str) -> np.ndarray:
    if isinstance(value, (str, bytes)) or value is None:
        raise ParameterTypeError(f"{name} must be a sequence of {N_PARTS} numbers, got {value!r}")
    try:
        raw = np.asarray(value)
        if raw.dtype.kind not in "iuf":  # refuse strings, booleans, complex, None
            raise TypeError
        arr = np.array(raw, dtype=float)
    except (TypeError, ValueError):
        raise ParameterTypeError(
            f"{name} must be a sequence of {N_PARTS} numbers, got {value!r}"
        ) from None
    if arr.shape != (N_PARTS,):
        raise ParameterError(
            f"{name} must hold {N_PARTS} values (one per part), got shape {arr.shape}"
        )
    for i, v in enumerate(arr):
        if not np.isfinite(v) or v <= 0:
            raise ParameterError(
                f"{name}[{i}] must be finite and positive ({_UNITS[name]}), got {float(v)!r}"
            )
    arr.setflags(write=False)
    return arr


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """JSON object hook that refuses a key given twice (the last would win silently)."""
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ParameterError(f"duplicated key {key!r} in a JSON object")
        out[key] = value
    return out


@dataclass(frozen=True, eq=False)
class MuscleParameters:
    """Coefficients of the rheological muscle model (eq. 6).

    Parameters
    ----------
    K : array_like, shape (5,)
        Stiffness coefficients K0..K4 in N/m. Spring k joins masses k and k+1; spring 4
        joins mass 4 to the ground (origin bone).
    L : array_like, shape (5,)
        Damping coefficients L0..L4 in N s/m, arranged like ``K``.
    m : array_like, shape (5,)
        Reduced masses m0..m4 in kg.
    extra : dict, optional
        Further JSON fields (for example per-work tables); kept and written back unchanged.

    Raises
    ------
    ParameterError
        If a coefficient is not finite and positive, or there are not five of them; the
        message names the coefficient, its index and its value.
    """

    K: np.ndarray
    L: np.ndarray
    m: np.ndarray
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("K", "L", "m"):
            object.__setattr__(self, name, _coefficients(getattr(self, name), name))
        if not isinstance(self.extra, dict):
            raise ParameterTypeError(f"extra must be a dict, got {type(self.extra).__name__}")

    @classmethod
    def paper(cls) -> MuscleParameters:
        """The coefficients of the paper's figure C (Wojnicz & Wittbrodt 2010)."""
        return cls(
            K=[31000.0, 5000.0, 1500.0, 5000.0, 31000.0],
            L=[3100.0, 500.0, 150.0, 500.0, 3100.0],
            m=[5e-5, 0.01187, 0.076, 0.01187, 1.1e-4],
        )

    @property
    def time_constants(self) -> np.ndarray:
        """Relaxation times L/K of the parts in s."""
        return self.L / self.K

    @property
    def compliance(self) -> float:
        """Static compliance of the whole muscle, sum of 1/K_k, in m/N."""
        return float(np.sum(1.0 / self.K))

    def replace(self, **changes: Any) -> MuscleParameters:
        """Return a copy with some coefficients replaced."""
        data = {"K": self.K, "L": self.L, "m": self.m, "extra": dict(self.extra)}
        data.update(changes)
        return MuscleParameters(**data)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, MuscleParameters):
            return NotImplemented
        return (
            np.array_equal(self.K, other.K)
            and np.array_equal(self.L, other.L)
            and np.array_equal(self.m, other.m)
            and self.extra == other.extra
        )

    def __repr__(self) -> str:
        def fmt(a: np.ndarray) -> str:
            return "[" + ", ".join(f"{v:.6g}" for v in a) + "]"

        return f"MuscleParameters(K={fmt(self.K)}, L={fmt(self.L)}, m={fmt(self.m)})"

    # -- JSON ---------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The JSON form of the parameters: ``{"K": [...], "L": [...], "m": [...]}``."""
        out: dict[str, Any] = dict(self.extra)
        out.update({"K": self.K.tolist(), "L": self.L.tolist(), "m": self.m.tolist()})
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str = "parameters") -> MuscleParameters:
        """Build parameters from a mapping with keys ``K``, ``L`` and ``m`` (SI)."""
        if not isinstance(data, dict):
            raise ParameterError(f"{source}: expected a JSON object, got {type(data).__name__}")
        missing = [k for k in ("K", "L", "m") if k not in data]
        if missing:
            raise ParameterError(f"{source}: missing key(s) {missing}; expected K, L and m (SI)")
        extra = {k: v for k, v in data.items() if k not in ("K", "L", "m")}
        try:
            return cls(K=data["K"], L=data["L"], m=data["m"], extra=extra)
        except ParameterError as exc:
            raise ParameterError(f"{source}: {exc}") from None
        except TypeError as exc:
            raise ParameterTypeError(f"{source}: {exc}") from None

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> MuscleParameters:
        """Read parameters from a JSON file."""
        with open(path, "rb") as fh:
            raw = fh.read()
        text = decode_utf8(raw, os.fspath(path), ParameterError, "a JSON parameter file")
        try:
            data = json.loads(text, object_pairs_hook=_unique_keys)
        except json.JSONDecodeError as exc:
            raise ParameterError(
                f"{os.fspath(path)}: not valid JSON (line {exc.lineno}, column {exc.colno}): "
                f"{exc.msg}"
            ) from None
        except RecursionError:
            raise ParameterError(f"{os.fspath(path)}: JSON nested too deeply") from None
        except ParameterError as exc:
            raise ParameterError(f"{os.fspath(path)}: {exc}") from None
        return cls.from_dict(data, source=os.fspath(path))

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write parameters to a JSON file (complete or not at all)."""
        from .io.atomic import atomic_write_text

        atomic_write_text(path, json.dumps(self.to_dict(), indent=2) + "\n")
