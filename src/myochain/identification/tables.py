"""Tables of identified coefficients: one row per step, per kind of work, or pooled.

A row gives the kind of work (lengthening p = w, shortening p = s), the range of muscle
elongation it covers (``-x0`` in m, measured from the unloaded state: the muscle length
minus its minimum), the stiffness ``K0..K4`` (N/m) and damping ``L0..L4`` (N s/m), and for
the grey-box method their standard errors.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._plotting import plot_doc
from ..errors import IdentificationError
from ..parameters import N_PARTS, MuscleParameters

__all__ = [
    "Estimate",
    "estimates_to_json",
    "estimates_from_json",
    "estimates_frame",
    "plot_estimates",
    "pool_parameters",
]


@dataclass(frozen=True)
class Estimate:
    """Coefficients identified on one step, one kind of work, or the whole protocol.

    Attributes
    ----------
    label : str
        ``"step 3"``, ``"lengthening"``, ``"shortening"`` or ``"all"``.
    work : str
        ``"lengthening"``, ``"shortening"`` or ``"both"``.
    steps : tuple of int
        Step numbers used.
    elongation : tuple of float
        Range of muscle elongation ``(begin, end)`` covered, m (``-x0`` at the steady
        states; for a shortening step ``begin > end``).
    K, L : numpy.ndarray
        Stiffness (N/m) and damping (N s/m) of the five parts.
    K_se, L_se : numpy.ndarray or None
        Standard errors (grey-box method only).
    valid : bool
        False when a coefficient could not be computed (see ``note``).
    note : str
        What was done or went wrong (zero denominators, fallbacks, conditioning).
    info : dict
        Method-specific extras (``t_m``, conditioning of eq. 4, ...).
    """

    label: str
    work: str
    steps: tuple[int, ...]
    elongation: tuple[float, float]
    K: np.ndarray
    L: np.ndarray
    K_se: np.ndarray | None = None
    L_se: np.ndarray | None = None
    valid: bool = True
    note: str = ""
    info: dict[str, Any] = field(default_factory=dict)

    def row(self) -> dict[str, Any]:
        """A flat row: label, work, steps, elongation (m), K0..K4, L0..L4 (and SEs)."""
        out: dict[str, Any] = {
            "label": self.label,
            "work": self.work,
            "steps": " ".join(str(s) for s in self.steps),
            "elongation_begin": float(self.elongation[0]),
            "elongation_end": float(self.elongation[1]),
        }
        for name in ("K", "L", "K_se", "L_se"):
            values = getattr(self, name)
            if values is None:
                continue
            for k in range(N_PARTS):
                out[f"{name[0]}{k}{name[1:]}"] = float(values[k])
        out.update({k: v for k, v in self.info.items() if np.isscalar(v)})
        out["valid"] = self.valid
        out["note"] = self.note
        return out


def _floats(a: np.ndarray | None) -> list[float | None] | None:
    """Values as a JSON list; a value that could not be computed (NaN) becomes null."""
    return None if a is None else [float(v) if np.isfinite(v) else None for v in a]


def estimates_to_json(estimates: Iterable[Estimate]) -> list[dict[str, Any]]:
    """Rows as JSON-ready dicts.

    Parameters
    ----------
    estimates : iterable of Estimate
        The rows.

    Returns
    -------
    list of dict
        ``label``, ``work``, ``steps``, ``elongation`` (m), ``K`` (N/m), ``L`` (N s/m),
        optional ``K_se``, ``L_se``, ``valid``, ``note`` and the scalar extras.
    """
    out = []
    for e in estimates:
        d: dict[str, Any] = {
            "label": e.label,
            "work": e.work,
            "steps": list(e.steps),
            "elongation": _floats(np.asarray(e.elongation, dtype=float)),
            "K": _floats(e.K),
            "L": _floats(e.L),
            "valid": e.valid,
            "note": e.note,
        }
        if e.K_se is not None:
            d["K_se"] = _floats(e.K_se)
            d["L_se"] = _floats(e.L_se)
        d.update({k: v for k, v in e.info.items() if isinstance(v, (int, float, str))})
        out.append(d)
    return out


def estimates_from_json(rows: Sequence[dict[str, Any]], *, source: str = "table") -> list[Estimate]:
    """Rows written by :func:`estimates_to_json` back into :class:`Estimate` objects.

    Parameters
    ----------
    rows : sequence of dict
        JSON rows with at least ``work``, ``elongation`` (m), ``K`` and ``L`` (SI).
    source : str
        Where the rows came from, for error messages.

    Returns
    -------
    list of Estimate
    """
    out = []
    for i, r in enumerate(rows):
        try:
            K = np.asarray(r["K"], dtype=float)
            L = np.asarray(r["L"], dtype=float)
            el = tuple(float(v) for v in r["elongation"])
            work = str(r["work"])
        except (KeyError, TypeError, ValueError) as exc:
            raise IdentificationError(
                f"{source}, row {i}: expected keys work, elongation, K, L ({exc})"
            ) from None
        if K.shape != (N_PARTS,) or L.shape != (N_PARTS,) or len(el) != 2:
            raise IdentificationError(
                f"{source}, row {i}: K and L need 5 values and elongation 2 (m)"
            )
        se = {k: np.asarray(r[k], dtype=float) if k in r else None for k in ("K_se", "L_se")}
        out.append(
            Estimate(
                str(r.get("label", f"row {i}")),
                work,
                tuple(int(s) for s in r.get("steps", ())),
                (el[0], el[1]),
                K,
                L,
                se["K_se"],
                se["L_se"],
                bool(r.get("valid", True)),
                str(r.get("note", "")),
            )
        )
    return out


def estimates_frame(estimates: Iterable[Estimate]):  # noqa: ANN201
    """The rows as a table.

    Parameters
    ----------
    estimates : iterable of Estimate
        Per-step or per-work estimates, one row each, in the order given.

    Returns
    -------
    pandas.DataFrame
        One row per estimate (SI units), see :meth:`Estimate.row`.
    """
    import pandas as pd

    return pd.DataFrame([e.row() for e in estimates])


def pool_parameters(
    estimates: Sequence[Estimate], masses: np.ndarray, *, what: str = "steps"
) -> MuscleParameters:
    """Median of the valid rows' K and L with the given masses.

    Parameters
    ----------
    estimates : sequence of Estimate
        The rows; invalid ones are ignored.
    masses : numpy.ndarray, shape (5,)
        Masses in kg.
    what : str
        What the rows are, for error messages.

    Returns
    -------
    MuscleParameters
        Pooled K (N/m), L (N s/m) and the masses.

    Raises
    ------
    IdentificationError
        If no row is valid or a pooled coefficient is not positive.
    """
    valid = [e for e in estimates if e.valid]
    if not valid:
        raise IdentificationError(
            f"no valid {what} to pool: " + "; ".join(e.note for e in estimates)
        )
    K = np.median([e.K for e in valid], axis=0)
    L = np.median([e.L for e in valid], axis=0)
    for name, arr in (("K", K), ("L", L)):
        bad = np.flatnonzero(~(arr > 0))
        if bad.size:
            raise IdentificationError(
                f"pooled {name}{int(bad[0])} = {arr[bad[0]]:.6g} is not positive: the {what} "
                "do not determine it (too noisy or ill-conditioned data)"
            )
    return MuscleParameters(K, L, masses)


@plot_doc(panels="K0..K4, then L0..L4", layout="shape (2, 5): K in the first row, L in the second")
def plot_estimates(
    estimates: Sequence[Estimate],
    *,
    truth: MuscleParameters | None = None,
    title: str | None = None,
    default_title: str = "Identified coefficients per step",
    ax: Any = None,
    fig: Any = None,
):  # noqa: ANN201
    """Plot K and L of each part against the step (error bars where SEs are known).

    Parameters
    ----------
    estimates : sequence of Estimate
        The rows, in order.
    truth : MuscleParameters or Muscle, optional
        Reference values drawn as dashed lines.
    default_title : str
        Title when none is given (on a figure the plot draws itself).
    """
    from .._plotting import panels
    from ..model import as_muscle

    if truth is not None:
        truth = as_muscle(truth, "truth").params
    p = panels(2, N_PARTS, ax=ax, fig=fig, figsize=(13, 5), sharex=True)
    axes = p.axes
    x = np.arange(len(estimates))
    colors = {"lengthening": "tab:blue", "shortening": "tab:orange"}
    for row, name, unit in ((0, "K", "N/m"), (1, "L", "N s/m")):
        for k in range(N_PARTS):
            a = axes[row, k]
            for i, e in enumerate(estimates):
                if not e.valid:
                    continue
                se = getattr(e, f"{name}_se")
                a.errorbar(
                    x[i],
                    getattr(e, name)[k],
                    yerr=None if se is None else se[k],
                    fmt="o",
                    color=colors.get(e.work, "tab:gray"),
                    ms=4,
                )
            if truth is not None:
                a.axhline(getattr(truth, name)[k], color="k", lw=0.8, ls="--")
            a.set_title(f"{name}{k}", fontsize="small")
            if k == 0:
                a.set_ylabel(f"{name} [{unit}]")
            a.grid(True)
    for a in axes[1]:
        a.set_xticks(x, [e.label.replace("step ", "") for e in estimates], fontsize="x-small")
        a.set_xlabel("step")
    return p.done(
        title, default_title + " (blue: lengthening, orange: shortening, dashed: reference)"
    )
