"""The result of :func:`myochain.forces.inversion.invert`: named force signals with uncertainties."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._plotting import plot_doc
from ..errors import SignalNameError
from ..signals import NODAL_FORCES, unit_of

__all__ = ["InternalForces"]


@dataclass
class InternalForces:
    """Internal forces recovered from a recording.

    Attributes
    ----------
    t : numpy.ndarray, shape (N,)
        Sample times in s.
    model : str
        ``"balanced"`` (eq. 5), ``"unbalanced"`` (eq. 7) or ``"joint"``.
    signals : dict of str to numpy.ndarray
        ``f1..f4`` and the model's element forces (N): ``P1, P2, P3`` (balanced) or
        ``P11, P12, P2, P31, P32`` (unbalanced, joint).
    sd : dict of str to numpy.ndarray
        Standard deviations (N) of the signals for which the method gives them.
    closure : str or None
        How P2 was fixed (``"least-imbalance"`` or ``"emg"``); None for the balanced model.
    kinematics : str
        Where velocities and accelerations came from.
    balance : BalanceTest or None
        Consistency test of the balanced model (the documentation's numerical notes, what the motion determines).
    rank : RankDiagnosis or None
        Rank of eq. 7 (unbalanced and joint).
    line1_residual : numpy.ndarray or None
        ``P_p - P_ext - P_a`` (N), line 1 of eq. 7 evaluated with the kernels of eqs. 8-9.
    joint : JointEstimate or None
        The Kalman-smoother estimate (joint model).
    work : str
        Parameters used: ``"single parameter set"`` or ``"work-dependent"``.
    notes : list of str
        What was done, in words.
    initial_state : numpy.ndarray or None
        Estimated state at ``t[0]`` (joint), used by :func:`verify`.
    warnings : list of str
        What the user should know before trusting the numbers, one plain line each
        (empty for a clean recording).
    """

    t: np.ndarray
    model: str
    signals: dict[str, np.ndarray]
    sd: dict[str, np.ndarray] = field(default_factory=dict)
    closure: str | None = None
    kinematics: str = ""
    balance: Any = None
    rank: Any = None
    line1_residual: np.ndarray | None = None
    joint: Any = None
    work: str = "single parameter set"
    notes: list[str] = field(default_factory=list)
    initial_state: np.ndarray | None = None
    warnings: list[str] = field(default_factory=list)

    @property
    def names(self) -> tuple[str, ...]:
        """Signal names, nodal forces first."""
        return tuple(self.signals)

    @property
    def element_names(self) -> tuple[str, ...]:
        """The model's element forces."""
        return tuple(n for n in self.signals if n not in NODAL_FORCES)

    @property
    def nodal(self) -> np.ndarray:
        """``f1..f4`` as a 4 x N array (N)."""
        return np.vstack([self.signals[n] for n in NODAL_FORCES])

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "t":
            return self.t
        if name.startswith("sd_") and name[3:] in self.sd:
            return self.sd[name[3:]]
        try:
            return self.signals[name]
        except KeyError:
            known = ["t", *self.signals, *(f"sd_{n}" for n in self.sd)]
            raise SignalNameError(f"no signal {name!r}; expected one of {known}") from None

    def to_pandas(self):  # noqa: ANN201
        """Table with ``t`` (s), the forces (N) and ``sd_`` columns where known."""
        import pandas as pd

        data: dict[str, np.ndarray] = {"t": self.t}
        for n, v in self.signals.items():
            data[n] = v
        for n, v in self.sd.items():
            data[f"sd_{n}"] = np.broadcast_to(v, self.t.shape)
        return pd.DataFrame(data)

    def summary(self) -> str:
        """A few lines on what was estimated and how."""
        lines = [f"Internal forces, model {self.model!r} ({self.t.size} samples)"]
        lines.append(f"  kinematics: {self.kinematics}; parameters: {self.work}")
        if self.closure:
            lines.append(f"  P2 closure: {self.closure}")
        if self.rank is not None:
            lines.append(f"  {self.rank}")
        if self.balance is not None:
            lines.append("  " + str(self.balance).splitlines()[0])
        if self.line1_residual is not None:
            r = np.abs(self.line1_residual)
            lines.append(
                f"  line 1 of eq. 7 (kernels of eqs. 8-9): median |residual| {np.median(r):.3g} N, "
                f"max {r.max():.3g} N at t = {self.t[int(np.argmax(r))]:.4g} s (the kernel "
                "amplifies the interpolation of x0 by L0^2/m1 where the motion has kinks: "
                "load steps, and the first samples, where the kernels start from rest)"
            )
        lines.extend(f"  {n}" for n in self.notes)
        obs = getattr(self.joint, "observability", None)
        if obs is not None:
            lines.append("  what the markers determine (steady-state smoother, this noise level):")
            lines.extend(f"    {row}" for row in obs.table())
        lines.extend(f"  warning: {w}" for w in self.warnings)
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.summary()

    @plot_doc(panels="nodal, element forces", layout="shape (n_panels, 1)")
    def plot(  # noqa: ANN201
        self,
        truth: dict[str, np.ndarray] | None = None,
        *,
        title: str | None = None,
        ax: Any = None,
        fig: Any = None,
    ):
        """Nodal forces (top) and element forces (bottom), with +-2 sd bands where known.

        Parameters
        ----------
        truth : mapping of str to numpy.ndarray, optional
            Reference signals (same names, N samples) drawn dashed in black.
        """
        from .._plotting import panels

        groups = {"Nodal forces": list(NODAL_FORCES), "Element forces": list(self.element_names)}
        groups = {k: v for k, v in groups.items() if v}
        p = panels(len(groups), 1, ax=ax, fig=fig, sharex=True, figsize=(8, 3.2 * len(groups)))
        for a, (panel, names) in zip(p.flat, groups.items(), strict=True):
            for n in names:
                (line,) = a.plot(self.t, self.signals[n], label=n)
                if n in self.sd:
                    sd = np.broadcast_to(self.sd[n], self.t.shape)
                    a.fill_between(
                        self.t,
                        self.signals[n] - 2 * sd,
                        self.signals[n] + 2 * sd,
                        color=line.get_color(),
                        alpha=0.2,
                        linewidth=0,
                    )
                if truth is not None and n in truth:
                    a.plot(self.t, truth[n], "k--", linewidth=0.8)
            a.set_ylabel(f"{panel} [{unit_of('f1')}]")
            a.grid(True)
            a.legend(loc="upper right", fontsize="small", ncol=3)
        p.flat[-1].set_xlabel("Time [s]")
        return p.done(title, f"Internal forces ({self.model} model)")
