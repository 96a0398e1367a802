"""The paper's identification method (section 3): eq. 3 for K, eq. 4 for L, per step.

For each load step ``[t_{i-1}, t_i]`` of a stepwise protocol:

* **eq. 3** at the steady state ending the step gives the stiffness chain
  ``K0 = -P_ext / (x0 - x1)``, ``K_k = K_{k-1} (x_{k-1} - x_k) / (x_k - x_{k+1})``
  (``x5 = 0``, the origin bone). As written it is a *secant* from the unloaded state: the
  displacements are measured from the rest before the first step. The *incremental*
  option replaces ``P_ext`` and the displacements by their changes over the step
  (a tangent stiffness of the length range). A step ending at zero load has no secant
  (0/0); it uses the incremental form, and its row says so.
* **eq. 4** at one instant ``t_m`` inside the transient gives the damping chain
  ``L0 = (-P_ext - K0 (x0 - x1) - m0 a0) / (v0 - v1)``,
  ``L_k = (K_{k-1} (x_{k-1} - x_k) - K_k (x_k - x_{k+1}) + L_{k-1} (v_{k-1} - v_k)
  - m_k a_k) / (v_k - v_{k+1})`` with the masses given (from imaging). In the incremental
  form the loads and displacements are again changes from the previous steady state.

Default rule for ``t_m``: among the samples from ``tm_skip`` samples after the onset to
``tm_search`` of the step, the one at which the smallest of the five denominators of eq. 4,
each relative to its largest magnitude in that window, is largest (the best-conditioned
instant; for an overdamped step response it is shortly after the step). The row reports
``t_m``, the smallest relative denominator and the cancellation factor of eq. 4 (sum of the
magnitudes of a numerator's terms over the magnitude of the numerator; large means the
result is sensitive to errors in the data).

Separate coefficient sets come out for lengthening (p = w) and shortening (p = s) and per
length range (one per step). The method is exact on noise-free, settled data with exact
derivatives and fragile on noisy data (the documentation's numerical notes, estimation from noisy markers).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from .._plotting import plot_doc
from .._validation import as_finite_array, check_choice
from ..errors import IdentificationError, ParameterError, ParameterTypeError
from ..io.plausibility import recording_scale_warnings
from ..io.recording import Recording, as_recording
from ..kinematics.result import kinematics_arrays
from ..model import Muscle, as_muscle
from ..parameters import N_PARTS, MuscleParameters
from ..signals import ACCELERATIONS, VELOCITIES
from .diagnostics import IdentificationWarning
from .segmentation import Segmentation, Step, segment_recording, window_mean
from .tables import Estimate, estimates_frame, estimates_to_json, plot_estimates, pool_parameters

__all__ = [
    "IdentificationWarning",
    "Kinematics",
    "PaperResult",
    "paper_identify",
    "eq3_stiffness",
    "eq4_damping",
    "resolve_masses",
    "reference_markers",
]


#: Relative size below which a denominator of eq. 3 (against the largest displacement of
#: the recording) or of eq. 4 (against its largest magnitude over the step's transient)
#: counts as zero in :func:`paper_identify`.
_EQ3_RTOL = 1e-9
_EQ4_RTOL = 1e-6


@dataclass(frozen=True)
class Kinematics:
    """Positions (m), velocities (m/s) and accelerations (m/s^2) of the five markers, (5, N)."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    source: str
    #: False for the recording's own derivative columns, True for smoothed markers.
    estimated: bool = True


def resolve_masses(masses: object) -> np.ndarray:
    """Masses m0..m4 in kg from an array or a model.

    Parameters
    ----------
    masses : array_like of 5, MuscleParameters, Muscle or None
        The masses in kg, or a model whose masses are taken; ``None`` is an error (they
        are required).

    Returns
    -------
    numpy.ndarray, shape (5,)
        The masses in kg.

    Raises
    ------
    IdentificationError
        If the masses are missing, or not 5 finite positive values.
    TypeError
        If ``masses`` is neither numbers nor a model.
    """
    if masses is None:
        raise IdentificationError(
            "masses m0..m4 (kg) are required: eq. 4 and the grey-box fit need them; they come "
            "from imaging (CT, MRI or ultrasound) in practice"
        )
    if isinstance(masses, (Muscle, MuscleParameters)):
        return np.array(as_muscle(masses, "masses").params.m, dtype=float)
    try:
        arr = np.asarray(masses, dtype=float)
    except (TypeError, ValueError):
        raise ParameterTypeError(
            "masses must be 5 values m0..m4 in kg, MuscleParameters or a Muscle, got "
            f"{type(masses).__name__}"
        ) from None
    if arr.shape != (N_PARTS,) or not np.all(np.isfinite(arr) & (arr > 0)):
        raise IdentificationError(
            f"masses must be 5 finite positive values m0..m4 in kg, got {masses!r}"
        )
    return arr


def reference_markers(recording: Recording, seg: Segmentation) -> np.ndarray:
    """Markers measured from the unloaded state when the recording has one.

    Parameters
    ----------
    recording : Recording, mapping of str to array_like, or pandas.DataFrame
        With columns ``x0..x4`` in m.
    seg : Segmentation
        Its steps; ``seg.reference`` is the window of the unloaded rest (or ``None``).

    Returns
    -------
    numpy.ndarray, shape (5, N)
        Displacements in m (minus the mean over the reference window, if any).
    """
    X = as_recording(recording).markers
    if seg.reference is not None:
        X = X - window_mean(X, seg.reference)[:, None]
    return X


def _kinematics(recording: Recording, X: np.ndarray, kinematics: Any) -> Kinematics:
    if kinematics is None and all(n in recording for n in VELOCITIES + ACCELERATIONS):
        V = np.vstack([recording[n] for n in VELOCITIES])
        A = np.vstack([recording[n] for n in ACCELERATIONS])
        return Kinematics(X, V, A, "recording columns v0..v4, a0..a4", estimated=False)
    if kinematics is None:
        try:
            from ..kinematics import estimate_kinematics
        except ImportError:
            raise IdentificationError(
                "eq. 4 needs marker velocities and accelerations: the recording has no "
                "v0..v4, a0..a4 columns and myochain.kinematics is not available; pass "
                "kinematics="
            ) from None
        # the stationary white-jerk model: eq. 4's figures are measured with it, and it is
        # several times faster than the selection (kinematics= takes another)
        kinematics = estimate_kinematics(recording.t, recording.markers, model="white-jerk")
        source = "myochain.kinematics.estimate_kinematics (white jerk)"
    else:
        source = type(kinematics).__name__
    shape = (N_PARTS, recording.t.size)
    P, V, A = kinematics_arrays(kinematics, shape)
    # Same reference as the markers: shift the estimated positions by the same offsets.
    offset = window_mean(recording.markers - X, slice(None))[:, None]
    return Kinematics(P - offset, V, A, source)


def _differences(x: np.ndarray) -> np.ndarray:
    """``x_k - x_{k+1}`` for k = 0..4 with ``x5 = 0`` (the origin bone)."""
    return np.append(x[:-1] - x[1:], x[-1])


def _zero_denominator(
    diff: np.ndarray, scale: object, rtol: float, equation: int, symbol: str, what: str
) -> str | None:
    """Why a chain of eq. 3 (``symbol`` "x") or eq. 4 ("v") cannot be solved, or None.

    ``diff`` are the five denominators ``symbol_k - symbol_{k+1}``; one is taken as zero
    when it is not finite or its magnitude is at most ``rtol`` times ``scale`` (a scalar
    or one reference magnitude per part).
    """
    scale = np.broadcast_to(np.asarray(scale, dtype=float), diff.shape)
    ref = np.where(scale > 0, scale, 1.0)
    coef = "K" if equation == 3 else "L"
    unknown = np.flatnonzero(~np.isfinite(diff))
    if unknown.size:
        k = int(unknown[0])
        names = f"{symbol}{k} or {symbol}{k + 1}" if k < N_PARTS - 1 else f"{symbol}4"
        return f"unknown denominator in eq. {equation} for {coef}{k} ({names} not observed)"
    zero = np.flatnonzero(np.abs(diff) <= rtol * ref)
    if not zero.size:
        return None
    k = int(zero[0])
    pair = f"{symbol}{k} = {symbol}{k + 1}" if k < N_PARTS - 1 else f"{symbol}4 = 0"
    return f"zero denominator in eq. {equation} for {coef}{k} (equal {what}, {pair})"


def _tolerance(scale: object, rtol: object) -> tuple[np.ndarray | None, float]:
    if isinstance(rtol, (bool, np.bool_)) or not isinstance(
        rtol, (int, float, np.integer, np.floating)
    ):
        raise ParameterTypeError(f"rtol must be a real number, got {type(rtol).__name__}")
    if not (np.isfinite(rtol) and rtol >= 0):
        raise ParameterError(f"rtol must be finite and non-negative, got {rtol!r}")
    if scale is None:
        return None, float(rtol)
    arr = as_finite_array(scale, "scale")
    if arr.shape not in ((), (N_PARTS,)) or np.any(arr < 0):
        raise ParameterError(
            f"scale must be one non-negative value or 5 of them, got {arr.tolist()!r}"
        )
    return arr, float(rtol)


def _chain_inputs(load: object, **arrays: object) -> tuple[float, dict[str, np.ndarray]]:
    if isinstance(load, (bool, np.bool_)):
        raise ParameterTypeError("load must be a real number (N), got bool")
    return float(as_finite_array(load, "load", ndim=0)), {
        name: as_finite_array(value, name, shape=(N_PARTS,)) for name, value in arrays.items()
    }


def eq3_stiffness(
    load: float, x: np.ndarray, *, scale: float | None = None, rtol: float = 1e-9
) -> np.ndarray:
    """Eq. 3: the stiffness chain K0..K4 from a steady state.

    ``K0 = -P / (x0 - x1)`` and ``K_k = K_{k-1} (x_{k-1} - x_k) / (x_k - x_{k+1})``, with
    ``x5 = 0``. Pass changes of load and displacement for the incremental form.

    Parameters
    ----------
    load : float
        Steady ``P_ext`` in N (or its change over the step).
    x : array_like, shape (5,)
        Steady displacements ``x0..x4`` in m from the unloaded state (or their changes).
    scale : float, optional
        Magnitude (m) the denominators are compared with; default ``max |x|``.
    rtol : float
        A denominator ``x_k - x_{k+1}`` of magnitude at most ``rtol * scale`` counts as zero.

    Returns
    -------
    numpy.ndarray, shape (5,)
        Stiffness coefficients K0..K4 in N/m.

    Raises
    ------
    ParameterError
        If ``x`` is not 5 finite values, ``load`` is not finite, or ``scale`` or ``rtol``
        is negative.
    IdentificationError
        If a denominator is zero (two equal displacements, or ``x4 = 0``); the message
        names the part.
    """
    load, arrays = _chain_inputs(load, x=x)
    scale, rtol = _tolerance(scale, rtol)
    x = arrays["x"]
    d = _differences(x)
    why = _zero_denominator(
        d, np.max(np.abs(x)) if scale is None else scale, rtol, 3, "x", "displacements"
    )
    if why is not None:
        raise IdentificationError(why)
    K = np.empty(N_PARTS)
    K[0] = -load / d[0]
    for k in range(1, N_PARTS):
        K[k] = K[k - 1] * d[k - 1] / d[k]
    return K


def eq4_damping(
    load: float,
    x: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    K: np.ndarray,
    m: np.ndarray,
    *,
    scale: object = None,
    rtol: float = 1e-9,
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 4: the damping chain L0..L4 (N s/m) at one instant.

    Parameters
    ----------
    load : float
        ``P_ext(t_m)`` in N (or its change from the previous steady state).
    x, v, a : array_like, shape (5,)
        Displacements (m; or changes), velocities (m/s), accelerations (m/s^2) at ``t_m``.
    K : array_like, shape (5,)
        Stiffness from eq. 3, N/m.
    m : array_like, shape (5,)
        Masses in kg.
    scale : float or array_like of 5, optional
        Magnitude (m/s) each denominator ``v_k - v_{k+1}`` is compared with, e.g. its
        largest magnitude over the transient; default ``max |v_k - v_{k+1}|`` at ``t_m``.
    rtol : float
        A denominator of magnitude at most ``rtol * scale`` counts as zero.

    Returns
    -------
    L : numpy.ndarray
        Damping coefficients, N s/m.
    cancellation : numpy.ndarray
        For each part, the sum of the magnitudes of the numerator's terms over the
        magnitude of the numerator (1 = no cancellation).

    Raises
    ------
    ParameterError
        If an array is not 5 finite values, ``load`` is not finite, or ``scale`` or
        ``rtol`` is negative.
    IdentificationError
        If a denominator is zero (two equal velocities, or ``v4 = 0``); the message names
        the part.
    """
    load, arrays = _chain_inputs(load, x=x, v=v, a=a, K=K, m=m)
    scale, rtol = _tolerance(scale, rtol)
    x, v, a, K, m = (arrays[n] for n in ("x", "v", "a", "K", "m"))
    d = _differences(x)
    dv = _differences(v)
    why = _zero_denominator(
        dv, np.max(np.abs(dv)) if scale is None else scale, rtol, 4, "v", "velocities"
    )
    if why is not None:
        raise IdentificationError(why)
    L = np.empty(N_PARTS)
    canc = np.empty(N_PARTS)
    terms = [-load, -K[0] * d[0], -m[0] * a[0]]
    L[0] = sum(terms) / dv[0]
    canc[0] = sum(abs(t) for t in terms) / abs(sum(terms))
    for k in range(1, N_PARTS):
        terms = [K[k - 1] * d[k - 1], -K[k] * d[k], L[k - 1] * dv[k - 1], -m[k] * a[k]]
        L[k] = sum(terms) / dv[k]
        canc[k] = sum(abs(t) for t in terms) / abs(sum(terms))
    return L, canc


@dataclass
class PaperResult:
    """Result of the paper's method: one row per step, per kind of work, and pooled.

    Attributes
    ----------
    steps : list of Estimate
        One row per load step: length range, kind of work, K^p_k (eq. 3), L^p_k (eq. 4).
    works : list of Estimate
        Medians over the valid steps of each kind of work.
    params : MuscleParameters
        Pooled estimate (medians over all valid steps) with the given masses.
    segmentation : Segmentation
        The steps used.
    stiffness : str
        ``"secant"`` (eq. 3 as written) or ``"incremental"``.
    kinematics_source : str
        Where the velocities and accelerations came from.
    """

    steps: list[Estimate]
    works: list[Estimate]
    params: MuscleParameters
    segmentation: Segmentation
    stiffness: str
    kinematics_source: str

    method = "paper"

    def to_pandas(self):  # noqa: ANN201
        """The per-step table as a DataFrame (SI units)."""
        return estimates_frame(self.steps)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: pooled ``K``, ``L``, ``m`` and the per-step and per-work tables."""
        out = self.params.to_dict()
        out.update(
            method="paper",
            stiffness_form=self.stiffness,
            kinematics=self.kinematics_source,
            per_step=estimates_to_json(self.steps),
            per_work=estimates_to_json(self.works),
        )
        return out

    @plot_doc(panels="K0..K4, then L0..L4", layout="shape (2, 5)")
    def plot(  # noqa: ANN201
        self,
        truth: MuscleParameters | None = None,
        *,
        title: str | None = None,
        ax: Any = None,
        fig: Any = None,
    ):
        """K and L of each step (blue lengthening, orange shortening).

        Parameters
        ----------
        truth : MuscleParameters or Muscle, optional
            Reference values drawn as dashed lines.
        """
        return plot_estimates(
            self.steps,
            truth=truth,
            title=title,
            default_title=f"Paper's method (eq. 3 {self.stiffness}, eq. 4)",
            ax=ax,
            fig=fig,
        )


def _choose_tm(step: Step, dv: np.ndarray, tm_skip: int, tm_search: float) -> int:
    n = step.steady_start - step.start
    lo = step.start + tm_skip
    hi = step.start + max(tm_skip + 1, int(tm_search * (step.stop - step.start)))
    hi = min(hi, step.start + n)
    window = dv[:, lo:hi]
    ok = np.all(np.isfinite(window), axis=0)
    if not ok.any():
        raise IdentificationError(
            f"step {step.number}: no sample with known velocities for t_m in the transient"
        )
    scale = np.nanmax(np.abs(window), axis=1, keepdims=True)
    scale[scale == 0] = 1.0
    score = np.where(ok, np.min(np.abs(window) / scale, axis=0), -1.0)
    return lo + int(np.argmax(score))


def paper_identify(
    recording: Recording | Any,
    masses: object,
    *,
    segmentation: Segmentation | None = None,
    stiffness: Literal["secant", "incremental"] = "secant",
    t_m: float | Sequence[float] | None = None,
    tm_skip: int = 1,
    tm_search: float = 0.25,
    kinematics: Any = None,
) -> PaperResult:
    """Identify K (eq. 3) and L (eq. 4) step by step, as the paper does.

    Parameters
    ----------
    recording : Recording, mapping of str to array_like, or pandas.DataFrame
        Markers ``x0..x4`` (m) and ``P_ext`` (N) of a stepwise protocol, with ``t`` (s).
    masses : array_like of 5, MuscleParameters or Muscle
        Masses m0..m4 in kg (they come from imaging in practice); required.
    segmentation : Segmentation, optional
        Steps and steady windows (default :func:`segment_recording` with its defaults).
    stiffness : {"secant", "incremental"}
        Eq. 3 as written (secant from the unloaded state) or with the changes over the step.
    t_m : float or sequence of float, optional
        The instant of eq. 4: a delay after each onset in s, or one absolute time per step
        in s; default: the rule of the module docstring.
    tm_skip : int
        Samples after the onset excluded from the default rule.
    tm_search : float
        Fraction of each step searched by the default rule.
    kinematics : object, optional
        With ``.position``, ``.velocity``, ``.acceleration`` (5, N) in SI; default: the
        recording's ``v0..v4``, ``a0..a4`` columns if present, else
        :func:`myochain.kinematics.estimate_kinematics` on the markers.

    Returns
    -------
    PaperResult

    Warns
    -----
    IdentificationWarning
        For a step that has not settled or has a zero denominator in eq. 3 or 4; the step
        is left out of the pooled estimates and its row says why.

    Raises
    ------
    IdentificationError
        Missing masses, no steps, no usable step, ``t_m`` outside its step.
    """
    recording = as_recording(recording)
    for line in recording_scale_warnings(recording):  # mm, or absolute positions
        warnings.warn(line, IdentificationWarning, stacklevel=2)
    m = resolve_masses(masses)
    check_choice(stiffness, "stiffness", ("secant", "incremental"))
    seg = segment_recording(recording) if segmentation is None else segmentation
    if not isinstance(seg, Segmentation):
        raise ParameterTypeError(f"segmentation must be a Segmentation, got {type(seg).__name__}")
    X = reference_markers(recording, seg)
    kin = _kinematics(recording, X, kinematics)
    t = recording.t
    P = recording["P_ext"]
    if t_m is not None and not np.isscalar(t_m) and len(t_m) != len(seg.steps):
        raise IdentificationError(
            f"t_m must be one delay (s) or one time per step ({len(seg.steps)}), got {len(t_m)}"
        )
    V = kin.velocity
    DV = np.vstack([V[:-1] - V[1:], V[-1:]])
    scale_x = float(np.nanmax(np.abs(X)))
    rows: list[Estimate] = []
    prev_mean = window_mean(X, seg.reference_window)
    for step in seg.steps:
        mean = window_mean(X, step.steady)
        before = prev_mean
        prev_mean = mean
        el = (float(-before[0]), float(-mean[0]))
        label = f"step {step.number}"
        problems: list[str] = []
        if not step.settled:
            problems.append(
                f"not settled (marker drift {step.drift:.3g} of the step over the steady "
                "window); make the step longer"
            )
        form = stiffness
        notes = []
        if form == "secant" and abs(step.load_after) <= seg.force_tol:
            form = "incremental"
            notes.append("zero end load: eq. 3 secant is 0/0, incremental form used")
        if form == "secant":
            load3, x3 = step.load_after, mean
        else:
            load3, x3 = step.load_after - step.load_before, mean - before
        d = _differences(x3)
        K = np.full(N_PARTS, np.nan)
        L = np.full(N_PARTS, np.nan)
        info: dict[str, Any] = {"stiffness_form": form}
        why = _zero_denominator(d, scale_x, _EQ3_RTOL, 3, "x", "displacements")
        if why is not None:
            problems.append(why)
        elif not problems:
            K = eq3_stiffness(load3, x3, scale=scale_x, rtol=_EQ3_RTOL)
            # eq. 4 at t_m
            if t_m is None:
                im = _choose_tm(step, DV, tm_skip, tm_search)
            else:
                tm = step_time = float(t_m if np.isscalar(t_m) else t_m[step.number - 1])
                if np.isscalar(t_m):
                    step_time = t[step.start] + tm
                im = int(np.argmin(np.abs(t - step_time)))
                if not (step.start <= im < step.stop):
                    raise IdentificationError(
                        f"step {step.number}: t_m = {t[im]:.6g} s lies outside the step "
                        f"[{t[step.start]:.6g}, {t[step.stop - 1]:.6g}] s"
                    )
            xm, vm, am = kin.position[:, im], kin.velocity[:, im], kin.acceleration[:, im]
            if form == "incremental":
                load4, x4 = P[im] - step.load_before, xm - before
            else:
                load4, x4 = P[im], xm
            step_dv = np.nanmax(np.abs(DV[:, step.start : step.steady_start]), axis=1)
            rel = np.abs(DV[:, im]) / np.where(step_dv > 0, step_dv, 1.0)
            info.update(t_m=float(t[im]), min_rel_denominator=float(rel.min()))
            why = _zero_denominator(DV[:, im], step_dv, _EQ4_RTOL, 4, "v", "velocities")
            gaps = [
                f"{name}{k}"
                for name, arr in (("x", x4), ("v", vm), ("a", am))
                for k in np.flatnonzero(~np.isfinite(arr))
            ] + ([] if np.isfinite(load4) else ["P_ext"])
            if gaps:
                problems.append(
                    f"eq. 4 at t_m = {t[im]:.6g} s: {', '.join(gaps)} not observed there; "
                    "choose another t_m"
                )
            elif why is not None:
                problems.append(f"{why} at t_m = {t[im]:.6g} s; choose t_m inside the transient")
            else:
                L, canc = eq4_damping(load4, x4, vm, am, K, m, scale=step_dv, rtol=_EQ4_RTOL)
                info["eq4_cancellation"] = float(np.max(canc))
        valid = not problems
        if problems:
            msg = f"{label} ({step.work}, t = {t[step.start]:.6g} s): " + "; ".join(problems)
            warnings.warn(msg + "; left out", IdentificationWarning, stacklevel=2)
            notes.extend(problems)
        rows.append(
            Estimate(
                label,
                step.work,
                (step.number,),
                el,
                K,
                L,
                valid=valid,
                note="; ".join(notes),
                info=info,
            )
        )
    params = pool_parameters(rows, m, what="steps")
    works = []
    for work in ("lengthening", "shortening"):
        group = [r for r in rows if r.work == work and r.valid]
        if not group:
            continue
        pooled = pool_parameters(group, m, what=f"{work} steps")
        ranges = [v for r in group for v in r.elongation]
        works.append(
            Estimate(
                work,
                work,
                tuple(s for r in group for s in r.steps),
                (min(ranges), max(ranges)) if work == "lengthening" else (max(ranges), min(ranges)),
                pooled.K,
                pooled.L,
                note=f"median of {len(group)} steps",
            )
        )
    if kin.estimated and any(r.valid for r in rows):
        warnings.warn(
            IdentificationWarning(
                "L by eq. 4 rests on velocities and accelerations smoothed from the markers, "
                "whose errors bias it either way (on a clean simulated record of the paper's "
                "muscle with 0.02 mm noise: L0 42 % low, L4 64 % high), and the paper's "
                "method gives no standard errors",
                hint="for K and L with standard errors use greybox_identify",
                cli_hint="for K and L with standard errors use --method greybox (the default)",
            ),
            stacklevel=2,
        )
    return PaperResult(rows, works, params, seg, stiffness, kin.source)
