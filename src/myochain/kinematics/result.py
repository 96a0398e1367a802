"""The result of :func:`myochain.kinematics.estimate_kinematics`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._plotting import plot_doc
from ..errors import ParameterError, ParameterTypeError, SignalNameError
from ..signals import derivative_names
from .selection import PREFERENCE_SE, ahead_of_adaptive

__all__ = ["KinematicsResult", "derivative_names", "kinematics_arrays"]


def kinematics_arrays(
    kinematics: object, shape: tuple[int, int]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity and acceleration arrays of a kinematics estimate, checked.

    Parameters
    ----------
    kinematics : KinematicsResult or object
        Anything with ``position``, ``velocity`` and ``acceleration`` arrays.
    shape : tuple of int
        The expected shape ``(markers, samples)``.

    Returns
    -------
    tuple of numpy.ndarray
        ``(x, v, a)`` in m, m/s and m/s^2.

    Raises
    ------
    TypeError
        If an attribute is missing.
    ParameterError
        If an array has the wrong shape.
    """
    try:
        arrays = tuple(
            np.asarray(getattr(kinematics, n), dtype=float)
            for n in ("position", "velocity", "acceleration")
        )
    except AttributeError:
        raise ParameterTypeError(
            f"kinematics must have position, velocity and acceleration arrays {shape}"
        ) from None
    for name, arr in zip(("position", "velocity", "acceleration"), arrays, strict=True):
        if arr.shape != tuple(shape):
            raise ParameterError(f"kinematics.{name} must have shape {shape}, got {arr.shape}")
    return arrays


@dataclass
class KinematicsResult:
    """Smoothed positions, velocities and accelerations of markers, with uncertainties.

    Attributes
    ----------
    t : numpy.ndarray, shape (N,)
        Sample times in s.
    names : tuple of str
        Marker names (e.g. ``("x0", ..., "x4")``).
    position, velocity, acceleration : numpy.ndarray, shape (n, N)
        RTS-smoothed estimates in m, m/s and m/s^2 (every sample, also in gaps).
    sd_position, sd_velocity, sd_acceleration : numpy.ndarray, shape (n, N)
        Their posterior standard deviations (same units).
    noise_sd : numpy.ndarray, shape (n,)
        Measurement-noise standard deviation used per marker, m (given or estimated).
    intensity : numpy.ndarray, shape (n,)
        Process intensity used per marker (unit :attr:`intensity_unit`).
    model : str
        Process model used, or ``"auto"`` for the average over the models weighted by
        :attr:`model_weights`.
    markers : numpy.ndarray, shape (n, N)
        The measured samples (NaN = missing), m.
    log_likelihood : numpy.ndarray, shape (n,)
        Log-likelihood of each marker's innovations at the noise levels used.
    estimated : dict of str to bool
        Which of ``"noise_sd"`` and ``"intensity"`` were estimated.
    model_log_likelihood : dict of str to float
        Total log-likelihood of every model tried (one entry unless ``model="auto"``).
    model_weights : dict of str to float
        Weight of every model tried in the estimates (posterior model probabilities).
    best_model : str
        The most likely model; :attr:`noise_sd`, :attr:`intensity` and
        :attr:`log_likelihood` are its values.
    intensity_unit : str
        Unit of :attr:`intensity`.
    selection : dict of str to float
        With ``model="select"``: every candidate's held-out log predictive density in nats
        (:mod:`myochain.kinematics.selection`); the largest was chosen. Empty otherwise.
    left_out : dict of str to str
        With ``model="select"``: candidates not scored, and why (the adaptive model where
        its banded posterior is not accurate in floating point). Empty otherwise.
    interval_intensity : numpy.ndarray, shape (n, N - 1), optional
        With the adaptive model: the intensity of every sampling interval
        (m^2/s^7); :attr:`intensity` is then their median.
    preference : dict of str to (float, float)
        With ``model="select"``: for every stationary candidate, its held-out score
        minus the adaptive model's and the standard error of that difference (nats;
        :func:`~myochain.kinematics.selection.prefer_adaptive`). Empty otherwise.
    notes : tuple of str
        What a user should know of the input and what was done to it: rounded time
        stamps taken as the uniform grid they come from (:mod:`myochain.io.timegrid`), a
        marker missing more than a few samples at an end (its estimate there
        extrapolates); printed by :meth:`summary`, and in :meth:`metadata` as ``notes``.
    reason : str
        With ``model="select"`` when it chose without comparing models (uneven time
        stamps, too few samples): what it chose and why; :meth:`choice` says it.
    """

    t: np.ndarray
    names: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    sd_position: np.ndarray
    sd_velocity: np.ndarray
    sd_acceleration: np.ndarray
    noise_sd: np.ndarray
    intensity: np.ndarray
    model: str
    markers: np.ndarray
    log_likelihood: np.ndarray
    estimated: dict[str, bool] = field(default_factory=dict)
    model_log_likelihood: dict[str, float] = field(default_factory=dict)
    model_weights: dict[str, float] = field(default_factory=dict)
    best_model: str = ""
    intensity_unit: str = "m^2/s^5"
    selection: dict[str, float] = field(default_factory=dict)
    left_out: dict[str, str] = field(default_factory=dict)
    interval_intensity: np.ndarray | None = None
    preference: dict[str, tuple[float, float]] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    reason: str = ""

    def _index(self) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        for i, name in enumerate(self.names):
            v, a = derivative_names(name)
            for key, arr, sd in (
                (name, self.position, self.sd_position),
                (v, self.velocity, self.sd_velocity),
                (a, self.acceleration, self.sd_acceleration),
            ):
                out[key] = arr[i]
                out[f"sd_{key}"] = sd[i]
        return out

    def keys(self) -> list[str]:
        """Column names of :meth:`to_pandas`, ``t`` first."""
        return list(self.to_pandas().columns)

    def __getitem__(self, key: str) -> np.ndarray:
        """One signal by name: ``"x0"``, ``"v0"``, ``"a0"``, ``"sd_v0"``, ... or ``"t"``."""
        if key == "t":
            return self.t
        index = self._index()
        try:
            return index[key]
        except (KeyError, TypeError):
            raise SignalNameError(
                f"unknown signal {key!r}; expected 't' or one of {sorted(index)}"
            ) from None

    def to_pandas(self):  # noqa: ANN201 - pandas is imported lazily
        """Table with ``t`` (s), positions, velocities, accelerations and their ``sd_`` columns.

        Columns: ``t, x0.., v0.., a0.., sd_x0.., sd_v0.., sd_a0..`` (SI units): the
        smoothed positions under the markers' names. ``myochain smooth`` writes them as
        ``xs0..`` (``xs_m`` for a marker ``m``) beside the raw markers it keeps.
        """
        import pandas as pd

        vs, as_ = zip(*(derivative_names(n) for n in self.names), strict=True)
        data: dict[str, np.ndarray] = {"t": self.t}
        groups = (
            (self.names, self.position, self.sd_position),
            (vs, self.velocity, self.sd_velocity),
            (as_, self.acceleration, self.sd_acceleration),
        )
        for keys, arr, _ in groups:
            data.update({k: arr[i] for i, k in enumerate(keys)})
        for keys, _, sd in groups:
            data.update({f"sd_{k}": sd[i] for i, k in enumerate(keys)})
        df = pd.DataFrame(data)
        df.attrs.update(self.metadata())
        return df

    def metadata(self) -> dict[str, str]:
        """The model and noise levels used, as text (written into CSV headers)."""
        out = {"model": self.model}
        if self.selection:
            out["selected by"] = "held-out log density [nats]: " + ", ".join(
                f"{k} {v:.6g}" for k, v in self.selection.items()
            )
        if len(self.model_weights) > 1:
            out["model weights"] = ", ".join(f"{k} {v:.4g}" for k, v in self.model_weights.items())
            out["best model"] = self.best_model
        if self.reason:
            out["chosen"] = self.reason
        if self.notes:
            out["notes"] = "; ".join(self.notes)
        return out | {
            "noise_sd [m]": " ".join(f"{v:.6g}" for v in self.noise_sd),
            f"intensity [{self.intensity_unit}]": " ".join(f"{v:.6g}" for v in self.intensity),
            "estimated": ", ".join(k for k, v in self.estimated.items() if v) or "none",
        }

    def choice(self) -> str:
        """One line: what ``model="select"`` chose, with its weights, and by which criterion.

        Returns
        -------
        str
            E.g. ``"chose adaptive by held-out prediction: no stationary model predicts
            every other sample from the rest better by more than 2 standard errors
            (...)"``, or ``"chose white-snap (weight 1) by held-out prediction (...;
            white-snap predicts better than the adaptive one by more than 2 standard
            errors (...))"`` with the weights of the others above 5e-4 and the names of
            the models ahead by more than 2 standard errors; for another model just the
            model's name.
        """
        if not self.selection:
            if self.reason:
                return f"chose {self.reason}"
            return f"process model: {self.model}"
        ranked = sorted(self.model_weights, key=self.model_weights.__getitem__, reverse=True)
        shown = [k for k in ranked[1:] if self.model_weights[k] >= 5e-4]
        others = "".join(f", {k} {self.model_weights[k]:.2g}" for k in shown)
        scores = ", ".join(
            f"{k} {self.selection[k]:.2f}"
            for k in sorted(self.selection, key=self.selection.__getitem__, reverse=True)
        )
        dropped = "".join(
            f"; {k} left out as inaccurate here ({why})" for k, why in self.left_out.items()
        )
        margins = ", ".join(f"{k} {d:+.2f} +- {se:.2f}" for k, (d, se) in self.preference.items())
        if self.model_weights.get("adaptive", 0.0) == 1.0 and self.preference:
            return (
                "chose adaptive by held-out prediction: no stationary model predicts every "
                f"other sample from the rest better by more than {PREFERENCE_SE:g} standard "
                f"errors (its log density minus the adaptive model's, nats: {margins})"
                f"{dropped}"
            )
        ahead = ahead_of_adaptive(self.preference)
        against = (
            f"; {' and '.join(ahead)} {'predicts' if len(ahead) == 1 else 'predict'} better "
            f"than the adaptive one by more than {PREFERENCE_SE:g} standard errors (log "
            f"density minus the adaptive model's: {margins})"
            if ahead
            else ""
        )
        return (
            f"chose {self.best_model} (weight {self.model_weights[self.best_model]:.2g}"
            f"{others}) by held-out prediction (log density in nats of every other sample "
            f"predicted from the rest: {scores}{against}){dropped}"
        )

    def summary(self) -> str:
        """A few lines: model, and per marker the noise levels and log-likelihood."""
        lines = [f"process model: {self.model}", *self.notes]
        if self.selection or self.reason:
            lines.append(self.choice())
        if self.model == "auto" and len(self.model_log_likelihood) > 1:
            lines.append(
                "log-likelihood (weight) by model: "
                + ", ".join(
                    f"{k} {v:.3f} ({self.model_weights.get(k, float('nan')):.3g})"
                    for k, v in self.model_log_likelihood.items()
                )
            )
        if len(self.model_weights) > 1:
            lines.append(f"per marker, the fit of the model of largest weight ({self.best_model}):")
        what = "median interval intensity" if self.best_model == "adaptive" else "intensity"
        for i, name in enumerate(self.names):
            lines.append(
                f"{name}: noise sd {self.noise_sd[i]:.4g} m, {what} "
                f"{self.intensity[i]:.4g} {self.intensity_unit}, "
                f"log-likelihood {self.log_likelihood[i]:.3f}"
            )
        return "\n".join(lines)

    @plot_doc(panels="position, velocity, acceleration", layout="shape (3, 1)")
    def plot(  # noqa: ANN201
        self,
        *,
        band: float = 2.0,
        title: str | None = None,
        ax: Any = None,
        fig: Any = None,
    ):
        """Position (with the measured samples), velocity and acceleration against time.

        Parameters
        ----------
        band : float
            Half-width of the shaded uncertainty band in standard deviations.
        """
        from .._plotting import panels as plot_panels

        p = plot_panels(3, 1, ax=ax, fig=fig, sharex=True, figsize=(8, 7.5))
        axes = p.flat
        every = max(1, self.t.size // 400)
        panels = (
            ("Position [m]", self.position, self.sd_position),
            ("Velocity [m/s]", self.velocity, self.sd_velocity),
            ("Acceleration [m/s^2]", self.acceleration, self.sd_acceleration),
        )
        for j, (a, (label, arr, sd)) in enumerate(zip(axes, panels, strict=True)):
            for i, name in enumerate(self.names):
                key = name if j == 0 else derivative_names(name)[j - 1]
                (line,) = a.plot(self.t, arr[i], lw=1.0, label=key)
                a.fill_between(
                    self.t,
                    arr[i] - band * sd[i],
                    arr[i] + band * sd[i],
                    color=line.get_color(),
                    alpha=0.25,
                    lw=0,
                )
                if j == 0:  # measured samples as dots a reader can see: at most ~400
                    a.plot(
                        self.t,
                        self.markers[i],
                        "o",
                        ms=2.5,
                        mfc="none",
                        mew=0.6,
                        color="0.3",
                        markevery=every,
                        zorder=3,
                    )
            a.set_ylabel(label)
            a.grid(True)
            a.legend(loc="upper right", fontsize="small", ncol=min(len(self.names), 5))
        axes[-1].set_xlabel("Time [s]")
        return p.done(
            title,
            f"Kalman-RTS kinematics ({self.model}); bands +/- {band:g} sd; grey circles: "
            + ("measured" if every == 1 else f"1 in {every} measured samples"),
        )
