"""Verification of the model with estimated forces (paper, section 5).

Quantitative: the muscle is simulated with the recorded ``P_ext`` and the estimated nodal
forces (zero-order hold; P11 = f1, P21 = f2, P31 = f3, P32 = -f4 give the same motion as
any element forces with those nodal forces), and the markers, velocities, accelerations
and the tendon forces of eqs. 10-11 are compared with the recording: RMSE, NRMSE
(:mod:`.metrics`) and R^2 per signal. The references are the recorded markers, the
recording's ``v``/``a`` columns (else the kinematics estimator's, else left out),
``P_ten_in`` = the recorded ``P_ext`` (eq. 10, the dynamometer) unless a ``P_ten_in``
column exists, and ``P_ten_or`` = ``-L4 v4 - K4 x4`` (eq. 11) from the reference
kinematics unless a ``P_ten_or`` column exists.

Qualitative: each part's force (part II: (P11 + P12)/2 or P1, part III: P2, part IV:
(P31 + P32)/2 or P3) against the EMG envelope of that part (``emg1``, ``emg2``, ``emg3``):
the correlation at zero lag and the lag (s) of the best correlation within ``max_lag``
(positive: the force follows the EMG, as with an electromechanical delay).

The simulation starts from the estimated state when the forces carry one (the joint
model), else at rest at the first recorded marker positions.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from .._plotting import plot_doc
from ..errors import ParameterError, ParameterTypeError, RecordingError, SignalNameError
from ..io.plausibility import marker_scale_warnings
from ..io.recording import as_recording
from ..model import Muscle, as_muscle
from ..parameters import MuscleParameters
from ..signals import ACCELERATIONS, NODAL_FORCES, POSITIONS, STATES, VELOCITIES, unit_of
from ..simulation import SimulationResult, simulate
from .closures import emg_envelope
from .inversion import _check, recording_kinematics
from .metrics import IPR_PERCENTILES, nrmse, r_squared, rmse
from .result import InternalForces

__all__ = ["SignalFit", "EMGComparison", "Verification", "verify", "part_forces"]

# Process models that can be re-run with given noise levels (``"auto"`` is an average).
_FIXED_MODELS = ("white-jerk", "constant-acceleration", "white-snap")


@dataclass(frozen=True)
class SignalFit:
    """Fit of one simulated signal to its reference: ``rmse`` (signal unit), ``nrmse``
    (RMSE / the reference's range between its 1st and 99th percentiles, so that a start-up
    spike of a few samples does not set it), ``r2`` and the reference's origin."""

    name: str
    unit: str
    rmse: float
    nrmse: float | None
    r2: float | None
    reference: str


@dataclass(frozen=True)
class EMGComparison:
    """A part's force against its EMG envelope: zero-lag correlation, best correlation and
    its lag in s (positive: force after EMG)."""

    part: str
    emg: str
    force: str
    correlation: float
    best_correlation: float
    lag: float


@dataclass
class Verification:
    """Result of :func:`verify`.

    Attributes
    ----------
    fits : list of SignalFit
        Quantitative comparison per signal.
    emg : list of EMGComparison
        Qualitative comparison per part with EMG.
    simulated : SimulationResult
        The simulation with the estimated forces.
    references : dict of str to numpy.ndarray
        The reference signals.
    notes : list of str
        What was left out and why.
    warnings : list of str
        What makes the comparison doubtful, one plain line each (markers whose scale
        suggests mm or absolute positions: :mod:`myochain.io.plausibility`).
    """

    fits: list[SignalFit]
    emg: list[EMGComparison]
    simulated: SimulationResult
    references: dict[str, np.ndarray]
    notes: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    def fit(self, name: str) -> SignalFit:
        """The fit of one signal."""
        for f in self.fits:
            if f.name == name:
                return f
        raise KeyError(f"no fit for {name!r}; have {[f.name for f in self.fits]}")

    def to_pandas(self):  # noqa: ANN201
        """One row per compared signal."""
        import pandas as pd

        return pd.DataFrame([asdict(f) for f in self.fits])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (SI units)."""
        return {
            "quantitative": [asdict(f) for f in self.fits],
            "qualitative": [asdict(e) for e in self.emg],
            "notes": list(self.notes),
            "warnings": list(self.warnings),
        }

    def to_json(self, path: str | None = None) -> str:
        """The summary as JSON text, also written to ``path`` (atomically) if given."""
        text = json.dumps(self.to_dict(), indent=2) + "\n"
        if path is not None:
            from ..io.atomic import atomic_write_text

            atomic_write_text(path, text)
        return text

    def __str__(self) -> str:
        lines = ["Verification (simulation with the estimated forces vs recording)"]
        rows = [("signal", "RMSE", "unit", "NRMSE", "R^2", "reference")]
        for f in self.fits:
            rows.append(
                (
                    f.name,
                    f"{f.rmse:.4g}",
                    f.unit or "-",
                    "n/a" if f.nrmse is None else f"{100 * f.nrmse:.2f} %",
                    "n/a" if f.r2 is None else f"{f.r2:.4f}",
                    f.reference,
                )
            )
        widths = [max(len(r[j]) for r in rows) for j in range(5)]
        align = ("<", ">", "<", ">", ">")
        for r in rows:
            cells = [f"{c:{a}{w}}" for c, a, w in zip(r[:5], align, widths, strict=True)]
            lines.append("  " + "  ".join(cells) + f"  {r[5]}")
        if self.fits:
            lo, hi = IPR_PERCENTILES
            lines.append(
                f"  NRMSE = RMSE / (P{hi:g} - P{lo:g}) of the reference (its range without "
                "the extreme 1 % at each end)"
            )
        for e in self.emg:
            lines.append(
                f"  {e.part}: {e.force} vs envelope({e.emg}): r = {e.correlation:+.3f}, "
                f"best {e.best_correlation:+.3f} at lag {1e3 * e.lag:+.1f} ms"
            )
        lines.extend(f"  note: {n}" for n in self.notes)
        lines.extend(f"  warning: {w}" for w in self.warnings)
        return "\n".join(lines)

    @plot_doc(panels="one per signal", layout="shape (n_signals, 1)")
    def plot(  # noqa: ANN201
        self,
        names: list[str] | None = None,
        *,
        title: str | None = None,
        ax: Any = None,
        fig: Any = None,
    ):
        """Simulated (solid) against reference (dashed) signals, one panel each.

        Parameters
        ----------
        names : list of str, optional
            Signals to draw (default: the markers and ``P_ten_or``).
        """
        from .._plotting import panels

        names = names or [f.name for f in self.fits if f.name in (*POSITIONS, "P_ten_or")]
        unknown = [n for n in names if n not in self.references]
        if unknown:
            raise SignalNameError(f"no reference for {unknown}; have {list(self.references)}")
        p = panels(len(names), 1, ax=ax, fig=fig, sharex=True, figsize=(8, 1.8 * len(names)))
        t = self.simulated.t
        for a, n in zip(p.flat, names, strict=True):
            a.plot(t, self.simulated[n], label=f"{n} simulated")
            a.plot(t, self.references[n], "k--", linewidth=0.8, label="reference")
            a.set_ylabel(f"{n} [{unit_of(n)}]")
            a.grid(True)
            a.legend(loc="upper right", fontsize="small")
        p.flat[-1].set_xlabel("Time [s]")
        return p.done(title, "Verification: model with estimated forces")


def part_forces(forces: Mapping[str, np.ndarray]) -> dict[str, tuple[str, np.ndarray]]:
    """Force of each active part (II, III, IV) from element forces.

    Parameters
    ----------
    forces : mapping of str to numpy.ndarray
        Element forces (N) of any model.

    Returns
    -------
    dict of str to (str, numpy.ndarray)
        Part name to the formula used and its samples (N).
    """
    out: dict[str, tuple[str, np.ndarray]] = {}
    if all(n in forces for n in ("P11", "P12")):
        out["II"] = ("(P11+P12)/2", 0.5 * (forces["P11"] + forces["P12"]))
    elif "P1" in forces:
        out["II"] = ("P1", forces["P1"])
    if "P2" in forces:
        out["III"] = ("P2", forces["P2"])
    elif all(n in forces for n in ("P21", "P22")):
        out["III"] = ("(P21+P22)/2", 0.5 * (forces["P21"] + forces["P22"]))
    if all(n in forces for n in ("P31", "P32")):
        out["IV"] = ("(P31+P32)/2", 0.5 * (forces["P31"] + forces["P32"]))
    elif "P3" in forces:
        out["IV"] = ("P3", forces["P3"])
    return out


def _lagged_correlation(
    force: np.ndarray, env: np.ndarray, dt: float, max_lag: float
) -> tuple[float, float, float]:
    def corr(a: np.ndarray, b: np.ndarray) -> float:
        a = a - a.mean()
        b = b - b.mean()
        den = float(np.sqrt((a @ a) * (b @ b)))
        return float(a @ b / den) if den > 0 else 0.0

    n = force.size
    kmax = min(int(round(max_lag / dt)), n // 2)
    best, best_lag = -np.inf, 0
    for k in range(-kmax, kmax + 1):
        c = corr(force[k:], env[: n - k]) if k >= 0 else corr(force[: n + k], env[-k:])
        if c > best:
            best, best_lag = c, k
    return corr(force, env), float(best), best_lag * dt


def _forces_table(forces: object, n: int) -> tuple[dict[str, np.ndarray], np.ndarray | None]:
    if isinstance(forces, InternalForces):
        return dict(forces.signals), forces.initial_state
    if hasattr(forces, "keys"):
        table = {k: np.asarray(forces[k], dtype=float) for k in forces.keys() if k != "t"}
        # a forces file written by invert keeps the joint estimate's state at t[0]
        z0 = getattr(forces, "metadata", {}).get("initial_state")
        if z0 is None:
            return table, None
        z0 = np.asarray(z0, dtype=float)
        if z0.shape != (len(STATES),) or not np.all(np.isfinite(z0)):
            raise RecordingError(
                f"the forces' metadata initial_state must be {len(STATES)} finite numbers "
                f"(x0..x4 in m, v0..v4 in m/s), got {z0.shape}"
            )
        return table, z0
    raise ParameterTypeError(
        f"forces must be InternalForces or a mapping with f1..f4, got {type(forces).__name__}"
    )


def verify(
    muscle: Muscle | MuscleParameters,
    recording: object,
    forces: object,
    *,
    kinematics: object = None,
    max_lag: float = 0.2,
    emg_cutoff: float = 6.0,
) -> Verification:
    """Verify the model: simulate with the estimated forces and compare with the recording.

    Parameters
    ----------
    muscle : Muscle or MuscleParameters
        The model (single parameter set).
    recording : Recording, mapping of str to array_like, or pandas.DataFrame
        As for :func:`invert`.
    forces : InternalForces or mapping
        Estimated forces with ``f1..f4`` (N), N samples each on the recording's grid; a
        mapping (e.g. a forces CSV read with :func:`myochain.read_recording`) may also hold
        element forces for the EMG comparison. The simulation starts from the joint
        estimate's state at ``t[0]``: that of an InternalForces, or the metadata
        ``initial_state`` of a forces file written by ``myochain invert``; else at rest
        (zero, as :func:`myochain.simulate` starts).
    kinematics : object, optional
        Reference velocities and accelerations (``velocity``, ``acceleration``, 5 x N)
        when the recording has no ``v``/``a`` columns; estimated if the kinematics
        estimator is available.
    max_lag : float
        Largest EMG lag searched, s.
    emg_cutoff : float
        Low-pass cut-off of the EMG envelopes in Hz.

    Returns
    -------
    Verification
    """
    muscle = as_muscle(muscle)
    for name, value, lowest in (
        ("max_lag", max_lag, "non-negative"),
        ("emg_cutoff", emg_cutoff, "positive"),
    ):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
            raise ParameterTypeError(
                f"{name} must be a number (s or Hz), got {type(value).__name__}"
            )
        if not np.isfinite(value) or value < 0 or (lowest == "positive" and value == 0):
            raise ParameterError(f"{name} must be finite and {lowest}, got {value!r}")
    rec = as_recording(recording)
    t, dt, markers, P_ext = _check(rec)
    table, z0 = _forces_table(forces, t.size)
    missing = [n for n in NODAL_FORCES if n not in table]
    if missing:
        raise RecordingError(f"forces lack column(s) {missing}; expected {list(NODAL_FORCES)}")
    for n, arr in table.items():
        if arr.shape != t.shape:
            raise RecordingError(
                f"forces column {n!r} has {arr.shape[0] if arr.ndim else 0} samples, the "
                f"recording {t.size}"
            )
    f = np.vstack([table[n] for n in NODAL_FORCES])
    if not np.all(np.isfinite(f)):
        raise RecordingError("forces f1..f4 must be finite (no missing samples)")
    inputs = {"P_ext": P_ext, "P11": f[0], "P21": f[1], "P31": f[2], "P32": -f[3]}
    if z0 is None:  # at rest at the first recorded marker positions
        z0 = np.zeros(10)
        for i, row in enumerate(markers):
            z0[i] = row[np.flatnonzero(np.isfinite(row))[0]]
    sim = simulate(muscle, t, inputs, initial_state=z0)
    notes: list[str] = []
    refs: dict[str, tuple[np.ndarray, str]] = {}
    for i, n in enumerate(POSITIONS):
        refs[n] = (markers[i], "recorded marker")
    exact = recording_kinematics(rec)
    if exact is not None:
        v, a = exact
        src = "recorded derivative"
    else:
        v = a = None
        if kinematics is None:
            try:
                from ..kinematics import estimate_kinematics

                # a stationary model, so the simulation below goes through the same
                # smoother with the same intensity (the default selection may average
                # models whose intensities have other units)
                kinematics = estimate_kinematics(t, markers, model="white-jerk")
            except ImportError:
                notes.append("velocities and accelerations not compared: no reference")
        if kinematics is not None:
            v = np.asarray(kinematics.velocity, dtype=float)
            a = np.asarray(kinematics.acceleration, dtype=float)
        src = "kinematics estimator"
    # A smoother cannot follow the sub-millisecond transients of a load step, so smoothed
    # recorded derivatives are compared with the simulated markers passed through the same
    # smoother (same model and noise levels): like with like. Exact derivatives in the
    # recording are compared with the simulated ones directly.
    simulated_derivatives: dict[str, np.ndarray] = {}
    if v is not None and exact is None and hasattr(kinematics, "noise_sd"):
        from ..kinematics import estimate_kinematics

        sim_markers = np.vstack([sim[n] for n in POSITIONS])
        sim_markers[~np.isfinite(markers)] = np.nan
        fixed = kinematics.model in _FIXED_MODELS
        if not fixed:  # selected, adaptive or auto: no one intensity to apply again
            notes.append(
                f"the simulation's derivatives smoothed with white jerk at its own "
                f"intensity; the recording's came from model {kinematics.model!r}"
            )
        smoothed = estimate_kinematics(
            t,
            sim_markers,
            model=kinematics.model if fixed else "white-jerk",
            noise_sd=kinematics.noise_sd,
            intensity=kinematics.intensity if fixed else None,
        )
        for i in range(len(POSITIONS)):
            simulated_derivatives[VELOCITIES[i]] = smoothed.velocity[i]
            simulated_derivatives[ACCELERATIONS[i]] = smoothed.acceleration[i]
        if "P_ten_or" not in rec:  # eq. 11 from smoothed v4 on both sides too
            K4, L4 = muscle.params.K[4], muscle.params.L[4]
            simulated_derivatives["P_ten_or"] = -L4 * smoothed.velocity[4] - K4 * sim["x4"]
        src = "kinematics estimator, applied to recording and simulation alike"
    if v is not None:
        for i, n in enumerate(VELOCITIES):
            refs[n] = (v[i], src)
        for i, n in enumerate(ACCELERATIONS):
            refs[n] = (a[i], src)
    refs["P_ten_in"] = (
        (rec["P_ten_in"], "recorded P_ten_in")
        if "P_ten_in" in rec
        else (P_ext, "recorded P_ext (eq. 10)")
    )
    if "P_ten_or" in rec:
        refs["P_ten_or"] = (rec["P_ten_or"], "recorded P_ten_or")
    elif v is not None:
        K4, L4 = muscle.params.K[4], muscle.params.L[4]
        refs["P_ten_or"] = (-L4 * v[4] - K4 * markers[4], "eq. 11 from reference kinematics")
    else:
        notes.append("P_ten_or not compared: no reference velocity v4")
    fits = []
    for n, (ref, origin) in refs.items():
        est = simulated_derivatives.get(n)
        if est is None:
            est = sim[n]
        fits.append(
            SignalFit(
                n,
                unit_of(n),
                rmse(ref, est),
                nrmse(ref, est, normalizer="ipr"),
                r_squared(ref, est),
                origin,
            )
        )
    comparisons = []
    emg = rec.emg
    parts = part_forces(table)
    for part, col in (("II", "emg1"), ("III", "emg2"), ("IV", "emg3")):
        if col not in emg:
            continue
        if part not in parts:
            notes.append(f"{col} given but no element force of part {part} to compare")
            continue
        name, pf = parts[part]
        env = emg_envelope(emg[col], dt, cutoff=emg_cutoff, name=col)
        c0, cb, lag = _lagged_correlation(pf, env, dt, max_lag)
        comparisons.append(EMGComparison(part, col, name, c0, cb, lag))
    return Verification(
        fits,
        comparisons,
        sim,
        {n: r for n, (r, _) in refs.items()},
        notes,
        marker_scale_warnings(POSITIONS, markers),
    )
