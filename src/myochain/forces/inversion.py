"""Internal forces from a recording: eqs. 5 and 7, and joint input-state estimation.

:func:`invert` always returns the four nodal forces ``f1..f4`` (they are all the motion
determines: see the documentation's numerical notes) and the element forces of the chosen model:

* ``"balanced"`` (eq. 5): ``P1, P2, P3`` by least squares, with the consistency test of
  :mod:`.balance`;
* ``"unbalanced"`` (eq. 7 with P21 = P22 = P2): ``P11, P12, P2, P31, P32``, the rank
  diagnosis of the five equations, line 1 evaluated with the kernels of eqs. 8-9 as a
  consistency residual, and P2 from an explicit closure (:mod:`.closures`);
* ``"joint"``: nodal forces and state by Kalman filter and RTS smoother of the muscle
  augmented with the forces (:mod:`.joint`), element forces by the same closures;
* ``"auto"`` (default): the model :func:`auto_model` chooses (the balanced model on
  exact derivatives, the joint model on markers alone or on estimated derivatives: the
  algebraic models would differentiate noise), the balanced model when ``kinematics``
  are given or the parameters are work-dependent (the joint model needs one set), and
  the unbalanced model instead of the balanced one when the balance test rejects.

With the joint model the result also carries what the recording determines
(:mod:`.observability`), checks of the filter's innovations (:mod:`.innovations`) and,
when the balance test accepts, whether the estimate keeps the balance within its sd.
Parameters loaded from a file written by ``myochain identify`` bring their standard
errors and verdict (``MuscleParameters.extra``): a flagged verdict gives a warning, and
the standard errors enter the joint model's force sd (linearised).

The algebraic models need velocities and accelerations: from ``kinematics`` if given,
else from the recording's ``v0..v4`` and ``a0..a4`` columns (exact derivatives, e.g. of a
simulation; estimated ones, with ``sd_`` columns, e.g. of ``myochain smooth``, are used
with their uncertainty: :mod:`myochain.io.kinematic_columns`), else from
:func:`myochain.kinematics.estimate_kinematics`.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import Any, Literal

import numpy as np

from .._validation import check_choice, check_time_grid
from ..errors import ParameterError, ParameterTypeError, RecordingError
from ..io.kinematic_columns import EstimatedKinematics, derivatives_kind, estimated_kinematics
from ..io.plausibility import marker_scale_warnings, reference_load_warning
from ..io.recording import Recording, as_recording
from ..kinematics.result import kinematics_arrays
from ..model import Muscle, as_muscle, is_piecewise
from ..parameters import MuscleParameters
from ..signals import ACCELERATIONS, NODAL_FORCES, POSITIONS, VELOCITIES
from .augmented import INTENSITY_UNITS
from .balance import MIN_STRETCH, balance_test, complete_stretch
from .closures import element_map, emg_closure, emg_envelope, least_imbalance
from .innovations import check_innovations
from .joint import HOLD_MARGIN, JointOptions
from .nodal import balanced_least_squares, nodal_forces_from_kinematics, unbalanced_rank
from .quality import balance_contradiction, parameter_quality, parameter_variance
from .result import InternalForces
from .work import piecewise_nodal_forces

__all__ = ["Model", "MODELS", "auto_model", "invert", "recording_kinematics"]

Model = Literal["auto", "balanced", "unbalanced", "joint"]
#: The models :func:`invert` knows.
MODELS = ("auto", "balanced", "unbalanced", "joint")
#: A fitted marker noise below this (m) is no measurement noise: a simulation's markers,
#: where what is left of the innovations is the rounding and the discretisation of the
#: model, neither Gaussian nor white, so the innovation checks say nothing (optical
#: marker systems are at some 1e-5 m).
NOISE_FREE_SD = 1e-9


def auto_model(rec: Recording | Mapping[str, Any]) -> tuple[Model, str]:
    """The model for a recording when the user did not choose one, and why.

    Eq. 5 is exact on exact derivatives (the ``v``, ``a`` columns of a simulation) and
    amplifies the errors of estimated ones (0.02 mm of marker noise puts errors of the
    size of the forces into it); the joint smoother estimates the forces with the motion
    from the markers alone.

    Parameters
    ----------
    rec : Recording or mapping
        The recording.

    Returns
    -------
    model : {"balanced", "joint"}
        ``"balanced"`` when the recording has exact ``v0..v4``, ``a0..a4``, else ``"joint"``.
    why : str
        One line for the user.
    """
    rec = as_recording(rec, "rec")
    kind = derivatives_kind(rec)
    if kind == "exact":
        return "balanced", "the recording has exact v0..v4 and a0..a4, eq. 5 uses them"
    if kind == "estimated":
        return "joint", (
            "v0..v4, a0..a4 are estimates (smoothed markers): eq. 5 amplifies their "
            "errors, so the joint smoother estimates the forces from the markers x0..x4"
        )
    return "joint", (
        "markers without v0..v4, a0..a4; the joint smoother estimates the forces with "
        "the motion instead of differentiating noisy markers"
    )


def _check(rec: Recording) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
    rec.require([*POSITIONS, "P_ext"])
    t, dt = check_time_grid(rec.t, f"{rec._where}: t", min_samples=10)
    P_ext = rec.P_ext
    if np.isnan(P_ext).any():
        k = int(np.argmax(np.isnan(P_ext)))
        raise RecordingError(
            f"{rec._where}: P_ext is missing at t = {float(t[k]):.9g} s (sample {k}); the external force "
            "must be complete (interpolate it or cut the record)"
        )
    markers = rec.markers
    for i, row in enumerate(markers):
        if not np.isfinite(row).any():
            raise RecordingError(f"{rec._where}: marker x{i} has no finite sample")
    return t, dt, markers, P_ext


def recording_kinematics(
    rec: Recording | Mapping[str, Any],
) -> tuple[np.ndarray, np.ndarray] | None:
    """Exact derivatives from the recording's ``v0..v4`` and ``a0..a4`` columns.

    Parameters
    ----------
    rec : Recording, mapping of str to array_like, or pandas.DataFrame
        The recording.

    Returns
    -------
    tuple of numpy.ndarray or None
        ``(v, a)``, 5 x N each (m/s, m/s^2), or None when a column is missing or the
        derivatives are estimates (``sd_`` columns, :mod:`myochain.io.kinematic_columns`).
    """
    rec = as_recording(rec, "rec")
    if derivatives_kind(rec) != "exact":
        return None
    v = np.vstack([rec[n] for n in VELOCITIES])
    a = np.vstack([rec[n] for n in ACCELERATIONS])
    return v, a


def _kinematics(
    rec: Recording, t: np.ndarray, markers: np.ndarray, kinematics: object
) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple | None, str, bool]:
    """(x, v, a, sd or None, description, exact)."""
    if kinematics is None:
        exact = recording_kinematics(rec)
        if exact is not None:
            x = markers
            v, a = exact
            for name, arr in (("x", x), ("v", v), ("a", a)):
                if np.isnan(arr).any():
                    k, n = (int(i) for i in np.argwhere(np.isnan(arr))[0])
                    raise RecordingError(
                        f"{rec._where}: {name}{k} is missing at sample {n}; the algebraic models "
                        "need complete kinematics (drop the v/a columns to use the kinematics "
                        "estimator, or use model='joint')"
                    )
            return x, v, a, None, "exact derivatives from the recording", True
        kinematics = estimated_kinematics(rec)
    if kinematics is not None:
        desc = "kinematics given by the caller"
        if isinstance(kinematics, EstimatedKinematics):
            desc = "estimated derivatives from the recording (v, a with sd_ columns)"
    else:
        try:
            from ..kinematics import estimate_kinematics
        except ImportError:
            raise RecordingError(
                f"{rec._where} has no v0..v4, a0..a4 columns and the kinematics estimator is "
                "not available: give kinematics=, add the derivative columns, or use "
                "model='joint'"
            ) from None
        # the stationary white-jerk model: the algebraic models' figures are measured with
        # it, and it is several times faster than the selection (kinematics= takes another)
        kinematics = estimate_kinematics(t, markers, model="white-jerk")
        desc = "kinematics estimator (white-jerk Kalman smoother of the markers)"
    x, v, a = kinematics_arrays(kinematics, markers.shape)
    for name, arr in (("position", x), ("velocity", v), ("acceleration", a)):
        if not np.all(np.isfinite(arr)):
            raise ParameterError(f"kinematics.{name} has non-finite values")
    sd = None
    names = ("sd_position", "sd_velocity", "sd_acceleration")
    if all(getattr(kinematics, n, None) is not None for n in names):
        sd = tuple(
            np.broadcast_to(np.asarray(getattr(kinematics, n), float), x.shape) for n in names
        )
    return x, v, a, sd, desc, False


def _elements(
    f: np.ndarray,
    rec: Recording,
    dt: float,
    closure: str | None,
    emg_cutoff: float,
) -> tuple[dict[str, np.ndarray], str, str]:
    """Element forces of eq. 7 by a closure: (forces, closure used, note)."""
    emg = rec.emg
    chosen = closure is None
    if chosen:
        closure = "emg" if "emg2" in emg else "least-imbalance"
    check_choice(closure, "closure", ("least-imbalance", "emg"))
    least = "P2 = (f1 + f2 - f3 - f4)/2 (least imbalance)"
    if closure == "least-imbalance":
        return least_imbalance(f), closure, least
    if "emg2" not in emg:
        raise RecordingError(
            f"{rec._where}: closure 'emg' needs the part-III EMG column 'emg2'; it has "
            f"{sorted(emg) or 'no EMG columns'}"
        )
    env = emg_envelope(emg["emg2"], dt, cutoff=emg_cutoff, name="emg2")
    if not np.any(env):  # a flat channel (unplugged, or zeroed by the export)
        if chosen:
            return (
                least_imbalance(f),
                "least-imbalance",
                least + (": the EMG column emg2 is zero throughout, so not the EMG closure"),
            )
        raise RecordingError(
            f"{rec._where}: closure 'emg' scales P2 by the envelope of 'emg2', which is zero "
            "throughout; use closure 'least-imbalance' (command line: --closure "
            "least-imbalance)"
        )
    forces, s = emg_closure(f, env)
    return forces, closure, f"P2 = {s:.4g} N x envelope(emg2) (EMG-informed closure)"


def _line1_residual(
    muscle: Muscle,
    t: np.ndarray,
    x: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    P_ext: np.ndarray,
    f: np.ndarray,
) -> np.ndarray:
    """``P_p - P_ext - P_a`` of eq. 7, line 1 (kernels of eqs. 8-9)."""
    from ..analysis.components import active_component, passive_component
    from ..analysis.kernels import KernelAccuracyWarning

    with warnings.catch_warnings():
        # A muscle whose modal kernels fail their check gets them evaluated in state
        # space, exactly: the residual is as accurate, and that is no news for a user who
        # asked for forces, not kernels.
        warnings.simplefilter("ignore", KernelAccuracyWarning)
        P_p = passive_component(muscle, t, x[0], v[0], a[0])  # eq. 8
        P_a = active_component(muscle, t, {n: f[i] for i, n in enumerate(NODAL_FORCES)})  # eq. 9
    return P_p - P_ext - P_a


def _closure_sd(closure: str, sd: dict[str, np.ndarray], joint: Any) -> dict[str, np.ndarray]:
    """Standard deviations of the element forces of a closure, from those of f1..f4.

    Least imbalance is linear in f: with the joint estimate the variances of the
    combinations come from its covariances per sample, else the nodal sds are taken as
    independent. With the EMG closure only P11
    and P32 (which do not depend on P2) get one.
    """
    if closure != "least-imbalance":
        return {"P11": sd["f1"], "P32": sd["f4"]}
    Lm = element_map()
    sdf = np.vstack([sd[n] for n in NODAL_FORCES])
    if joint is not None:
        var = joint.variance(Lm)
    else:
        var = Lm**2 @ sdf**2
    names = ("P11", "P12", "P2", "P31", "P32")
    return {n: np.sqrt(np.clip(v, 0.0, None)) for n, v in zip(names, var, strict=True)}


def _joint_options(options: object) -> JointOptions:
    if options is None:
        return JointOptions()
    if isinstance(options, JointOptions):
        return options
    raise ParameterTypeError(
        f"joint_options must be a JointOptions (myochain.forces.JointOptions), "
        f"got {type(options).__name__}"
    )


def _e3(values: np.ndarray) -> str:
    """Values in one format whatever their size (``[1.030e-05 2.492e-05]``): numpy's
    default prints small values as 0."""
    return np.array2string(np.asarray(values), formatter={"float_kind": lambda v: f"{v:.3e}"})


def _steps_by_kind(est: object) -> str:
    """`` (f2 x4, f3 x4, ...)``: what the joint estimate's steps changed, counted."""
    kinds = est.steps_frame()["stepped"].value_counts(sort=False)
    if kinds.empty:
        return ""
    return " (" + ", ".join(f"{k} x{n}" for k, n in sorted(kinds.items())) + ")"


def _hold_note(est: Any) -> str:
    """How the joint model took ``P_ext`` between samples, and why (empty when given)."""
    ll = est.hold_loglik
    if not ll:
        return ""
    gain = ll["foh"] - ll["zoh"]
    if est.hold == "foh":
        return (
            f"P_ext taken as linear between samples (first-order hold): {gain:.1f} nats "
            "more likely than held"
        )
    if abs(gain) <= HOLD_MARGIN:
        return ""  # a constant load, or one the markers cannot tell apart: nothing to say
    return f"P_ext held between samples: {-gain:.1f} nats more likely than linear"


def _prior_note(est: Any) -> str:
    """Which priors the joint estimate averaged, and why (empty when one alone is used)."""
    mixed = est.averaged
    if not mixed:
        return ""
    gaps = ", ".join(
        f"the {k} prior (weight {w:.2g}: its penalised log-likelihood "
        f"{est.prior_scores[est.prior] - est.prior_scores[k]:.1f} below)"
        for k, w in mixed.items()
    )
    return (
        f"averaged with {gaps}: the forces are the weighted mean of the two estimates, "
        "the bands include the spread between them; the line above is the leading prior's"
    )


def invert(
    muscle: Muscle | MuscleParameters | Any,
    recording: Recording | Mapping[str, Any],
    model: Model = "auto",
    *,
    closure: str | None = None,
    kinematics: object = None,
    noise_sd: float | None = None,
    span: float = 0.1,
    alpha: float = 0.01,
    emg_cutoff: float = 6.0,
    kernel_residual: bool = True,
    joint_options: JointOptions | None = None,
) -> InternalForces:
    """Recover the internal forces of the muscle from a recording.

    Parameters
    ----------
    muscle : Muscle, MuscleParameters or PiecewiseMuscle
        The model. A :class:`~myochain.identification.piecewise.PiecewiseMuscle`
        (work-dependent tables) is used sample by sample by the algebraic models (each
        part's coefficients follow the sign of its length rate); the joint model needs a
        single parameter set.
    recording : Recording, mapping of str to array_like, or pandas.DataFrame
        Columns ``t`` (s), ``x0..x4`` (m), ``P_ext`` (N); optional ``v0..v4``, ``a0..a4``
        (exact derivatives) and ``emg1..emg3`` (EMG of parts II, III, IV). NaN marks a
        missing marker sample (``P_ext`` must be complete).
    model : {"auto", "balanced", "unbalanced", "joint"}
        Which model (see the module notes); ``"auto"`` says in the notes which it chose
        and why.
    closure : {"least-imbalance", "emg"}, optional
        How P2 is fixed (unbalanced, joint); ``"emg"`` when an ``emg2`` column exists,
        else ``"least-imbalance"``.
    kinematics : object, optional
        Position, velocity and acceleration (5 x N, SI) with optional ``sd_position``,
        ``sd_velocity``, ``sd_acceleration``, e.g. the result of
        :func:`myochain.kinematics.estimate_kinematics`.
    noise_sd : float, optional
        Marker noise sd in m (balance test and joint model); estimated when omitted.
    span : float
        Span length of the balance test in s.
    alpha : float
        Significance level of the balance test (and of the joint model's step detector).
    emg_cutoff : float
        Low-pass cut-off of the EMG envelope in Hz.
    kernel_residual : bool
        Evaluate line 1 of eq. 7 with the kernels (unbalanced, joint).
    joint_options : JointOptions, optional
        Options of the joint model (basis, intensity, step detection, likelihood
        window); the defaults of :class:`~myochain.forces.joint.JointOptions` when
        omitted. A mapping of the same names is still accepted but deprecated.

    Returns
    -------
    InternalForces

    Raises
    ------
    RecordingError
        If a required column is missing, ``P_ext`` has gaps, or kinematics cannot be had.
    ParameterError
        On bad options.
    """
    check_choice(model, "model", MODELS)
    quality = parameter_quality(muscle)
    muscle = as_muscle(muscle, piecewise=True)
    rec = as_recording(recording)
    t, dt, markers, P_ext = _check(rec)
    notes: list[str] = []
    if rec.metadata.get("time"):  # rounded stamps the reader took as their uniform grid
        notes.append(str(rec.metadata["time"]))
    warns: list[str] = []
    piecewise = is_piecewise(muscle)
    if model != "auto":  # (the automatic choice calls invert again)
        warns.extend(marker_scale_warnings(POSITIONS, markers))
        loaded = reference_load_warning(t, markers, P_ext)
        if loaded:
            warns.append(loaded)
    if model == "auto":
        keywords = {
            "closure": closure,
            "kinematics": kinematics,
            "noise_sd": noise_sd,
            "span": span,
            "alpha": alpha,
            "emg_cutoff": emg_cutoff,
            "kernel_residual": kernel_residual,
            "joint_options": joint_options,
        }
        chosen, why = auto_model(rec)
        if kinematics is not None:
            chosen, why = "balanced", "kinematics given: eq. 5 uses their v and a"
        elif chosen == "joint" and piecewise:
            chosen = "balanced"
            why = "markers only, but work-dependent parameters (the joint model needs one set)"
        out = invert(muscle, rec, chosen, **keywords)
        if chosen == "balanced" and out.balance is not None and not out.balance.balanced:
            out = invert(muscle, rec, "unbalanced", **keywords)
            why += "; the balance test rejects balanced forces, so eq. 7"
        out.notes.insert(0, f"model {out.model!r} chosen automatically: {why}")
        return out
    sd: dict[str, np.ndarray] = {}
    work = (
        "work-dependent (per part, by the sign of its length rate)"
        if piecewise
        else ("single parameter set")
    )
    linear = muscle if not piecewise else None
    if model == "joint":
        if piecewise:
            raise ParameterError(
                "model='joint' needs a single parameter set (a Muscle); the algebraic models "
                "accept work-dependent tables"
            )
        from .joint import joint_estimate

        opts = _joint_options(joint_options)
        est = joint_estimate(
            muscle, t, markers, P_ext, alpha=alpha, noise_sd=noise_sd, **opts.keywords()
        )
        f = est.forces
        x, v = est.states[:5], est.states[5:]
        u = np.zeros((7, t.size))
        u[0], u[1], u[3], u[5], u[6] = P_ext, f[0], f[1], f[2], -f[3]
        a = (muscle.A[5:] @ est.states) + muscle.B[5:] @ u
        for i, n in enumerate(NODAL_FORCES):
            sd[n] = est.sd[i]
        desc = f"joint Kalman smoother ({est.route}, basis {est.basis!r})"
        notes.append(
            f"{est.prior} prior, intensities {_e3(est.intensity)} "
            f"{INTENSITY_UNITS[est.prior]}, "
            f"marker noise {est.noise_sd:.3g} m (maximum likelihood); {len(est.jumps)} "
            f"step{'' if len(est.jumps) == 1 else 's'} detected" + _steps_by_kind(est)
        )
        for note in (_prior_note(est), _hold_note(est), est.end_note()):
            if note:
                notes.append(note)
        exact_kin = False
        from .joint import _noise_guess

        sigma_md = _noise_guess(markers)
        if sigma_md > 0 and est.noise_sd > 1.5 * sigma_md:
            warns.append(
                f"model/data mismatch suspected: the innovations ({est.noise_sd:.3g} m) exceed "
                f"the marker noise ({sigma_md:.3g} m, second differences); check the parameters"
            )
        for w in (est.observability.warning(), est.timing_warning(), est.untaken_warning()):
            if w:
                warns.append(w)
        if est.noise_sd < NOISE_FREE_SD:
            notes.append(
                f"markers noise-free to {NOISE_FREE_SD:g} m (fitted noise {est.noise_sd:.2g} m, "
                "a simulation): innovation checks not run"
            )
        else:
            w = check_innovations(est.innovations, est.innovation_cov, alpha).warning()
            if w:
                warns.append(w)
        if quality.has_errors:
            est.add_parameter_uncertainty(
                *parameter_variance(muscle, quality, t, markers, P_ext, est)
            )
            for i, n in enumerate(NODAL_FORCES):
                sd[n] = est.sd[i]
            notes.append(
                "parameter standard errors propagated into the force sd (linearised, "
                f"{quality.source})"
            )
    else:
        est = None
        x, v, a, sd_kin, desc, exact_kin = _kinematics(rec, t, markers, kinematics)
        if piecewise:
            f, _ = piecewise_nodal_forces(muscle, x, v, a)
            sdf = None
        else:
            f, sdf = nodal_forces_from_kinematics(muscle, x, v, a, sd=sd_kin)
        if sdf is not None:
            sd.update({n: sdf[i] for i, n in enumerate(NODAL_FORCES)})
    signals = {n: f[i] for i, n in enumerate(NODAL_FORCES)}
    balance = None
    gaps = bool(np.isnan(markers).any())
    stretch = complete_stretch(t, markers) if gaps else (0, t.size)
    if stretch is not None and linear is not None:
        lo, hi = stretch
        tendon_cov = quality.tendon_covariance(linear.params.K[4], linear.params.L[4])
        balance = balance_test(
            linear,
            t[lo:hi],
            markers[:, lo:hi],
            P_ext[lo:hi],
            noise_sd=noise_sd,
            span=span,
            alpha=alpha,
            derivatives=(v[:, lo:hi], a[:, lo:hi]) if exact_kin else None,
            tendon_cov=tendon_cov,
        )
        if gaps:
            notes.append(
                f"balance test on {t[lo]:.4g}-{t[hi - 1]:.4g} s, the longest stretch without "
                "missing markers"
            )
        if tendon_cov is not None:
            notes.append(
                "balance test with the standard errors of K4 and L4 (the origin tendon's "
                "coefficients, the only ones it depends on besides the masses)"
            )
    elif gaps:
        notes.append(
            f"balance test not run: no stretch of {MIN_STRETCH:g} s without missing markers"
        )
    if balance is not None and not balance.balanced:
        warns.append(
            "the balance test rejects balanced forces; wrong K or L produce the same symptom"
            + (
                f" (the parameters' verdict is {quality.verdict!r})"
                if quality.verdict not in (None, "ok")
                else ""
            )
            + ": check the identification's diagnostics before reading this as a finding"
        )
    elif balance is not None and est is not None:
        w = balance_contradiction(est)
        if w:
            warns.append(w)
    if quality.verdict not in (None, "ok"):
        warns.append(quality.warning())
    rank = line1 = None
    used = None
    if model == "balanced":
        p, _, sdp = balanced_least_squares(
            f, None if not sd else np.vstack([sd[n] for n in NODAL_FORCES])
        )
        signals.update({"P1": p[0], "P2": p[1], "P3": p[2]})
        if sdp is not None:
            sd.update({"P1": sdp[0], "P2": sdp[1], "P3": sdp[2]})
        notes.append("P1, P2, P3 by least squares of eq. 5")
    else:
        elements, used, note = _elements(f, rec, dt, closure, emg_cutoff)
        signals.update(elements)
        notes.append(note)
        if linear is not None:
            rank = unbalanced_rank(linear)
            if kernel_residual and not np.isnan(x).any():
                line1 = _line1_residual(linear, t, x, v, a, P_ext, f)
        if sd:
            sd.update(_closure_sd(used, sd, est))
    initial = None if est is None else est.states[:, 0].copy()
    return InternalForces(
        t=t,
        model=model,
        signals=signals,
        sd=sd,
        closure=used,
        kinematics=desc,
        balance=balance,
        rank=rank,
        line1_residual=line1,
        joint=est,
        work=work,
        notes=notes,
        initial_state=initial,
        warnings=warns,
    )
