"""Named input/output pairs of the muscle and their state-space columns."""

from __future__ import annotations

from collections.abc import Iterable
from typing import NamedTuple

import numpy as np

from ..errors import SignalNameError
from ..model import Muscle
from ..signals import INPUTS, NODAL_FORCES, OUTPUTS, unit_of

__all__ = ["Pair", "parse_pairs", "input_columns", "PAIR_INPUTS", "DEFAULT_PAIRS"]

#: Input names a pair may use: the seven of eq. 6, the balanced forces ``P1, P2, P3``
#: (eq. 5, both forces of a part equal) and the nodal forces ``f1..f4``.
PAIR_INPUTS: tuple[str, ...] = INPUTS + ("P1", "P2", "P3") + NODAL_FORCES

#: Pairs analysed when none are given: insertion compliance and the transfer of the
#: belly forces to the insertion.
DEFAULT_PAIRS: tuple[tuple[str, str], ...] = (
    ("x0", "P_ext"),
    ("x4", "P_ext"),
    ("x0", "P2"),
    ("F_ins", "P_ext"),
    ("P_ten_or", "P_ext"),
)


class Pair(NamedTuple):
    """An output/input pair, e.g. ``Pair("x0", "P_ext")``.

    Parameters
    ----------
    output : str
        Output name (one of the 19 of :class:`~myochain.Muscle`).
    input : str
        Input name (:data:`PAIR_INPUTS`).
    """

    output: str
    input: str

    @property
    def label(self) -> str:
        """``"x0/P_ext"``."""
        return f"{self.output}/{self.input}"

    @property
    def unit(self) -> str:
        """Unit of the gain, e.g. ``"m/N"``."""
        return f"{unit_of(self.output) or '1'}/{unit_of(self.input) or '1'}"


def _check_pair(output: object, inp: object) -> Pair:
    if output not in OUTPUTS:
        raise SignalNameError(f"unknown output {output!r} in pair; expected one of {list(OUTPUTS)}")
    if inp not in PAIR_INPUTS:
        raise SignalNameError(f"unknown input {inp!r} in pair; expected one of {list(PAIR_INPUTS)}")
    return Pair(str(output), str(inp))


def parse_pairs(spec: object = None) -> list[Pair]:
    """Pairs from ``"x0:P_ext,x4:P11"``, a sequence of ``"out:in"`` strings or tuples.

    Parameters
    ----------
    spec : str, iterable of str or (str, str), optional
        The pairs; :data:`DEFAULT_PAIRS` when None.

    Returns
    -------
    list of Pair

    Raises
    ------
    TypeError
        If ``spec`` is neither a string nor an iterable of pairs.
    SignalNameError
        If an output or input name is unknown, or an entry is not ``output:input``.
    """
    if spec is None:
        return [Pair(*p) for p in DEFAULT_PAIRS]
    items: Iterable[object]
    if isinstance(spec, str):
        items = [s for s in spec.split(",") if s.strip()]
    elif isinstance(spec, Iterable) and not isinstance(spec, (bytes, dict)):
        items = spec
    else:
        raise TypeError(
            "pairs must be a string 'output:input,...' or an iterable of 'output:input' "
            f"strings or (output, input) tuples, got {type(spec).__name__}"
        )
    pairs = []
    for item in items:
        if isinstance(item, str):
            parts = [p.strip() for p in item.split(":")]
            if len(parts) != 2:
                raise SignalNameError(
                    f"pair {item!r} must have the form output:input, e.g. 'x0:P_ext'"
                )
            pairs.append(_check_pair(*parts))
        elif isinstance(item, tuple) and len(item) == 2:
            pairs.append(_check_pair(*item))
        else:
            raise SignalNameError(
                f"pair {item!r} must be 'output:input' or a tuple (output, input)"
            )
    if not pairs:
        raise SignalNameError("pairs must name at least one output:input pair")
    return pairs


def input_columns(muscle: Muscle, names: Iterable[str]) -> tuple[np.ndarray, np.ndarray]:
    """Columns of ``B`` and ``D`` for named inputs.

    Parameters
    ----------
    muscle : Muscle
        The model.
    names : iterable of str
        Input names (:data:`PAIR_INPUTS`).

    Returns
    -------
    B : numpy.ndarray, shape (10, q)
        Input columns (1/kg in the velocity rows).
    D : numpy.ndarray, shape (19, q)
        Feedthrough columns.
    """
    bs, ds = [], []
    for name in names:
        if name in INPUTS:
            kind, j = "full", INPUTS.index(name)
        elif name in NODAL_FORCES:
            kind, j = "nodal", 1 + NODAL_FORCES.index(name)
        elif name in ("P1", "P2", "P3"):
            kind, j = "balanced", int(name[1])
        else:
            raise SignalNameError(f"unknown input {name!r}; expected one of {list(PAIR_INPUTS)}")
        sys = {"full": muscle.ss, "nodal": muscle.nodal_ss, "balanced": muscle.balanced_ss}[kind]
        bs.append(np.asarray(sys.B)[:, j])
        ds.append(np.asarray(sys.D)[:, j])
    return np.array(bs).T, np.array(ds).T
