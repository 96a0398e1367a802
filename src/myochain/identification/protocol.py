"""The identification experiment of the paper's section 3: stepwise lengthening and shortening.

The inactive muscle starts unloaded (its minimum length), the external force ``P_ext`` is
raised stepwise to the maximum load (lengthening, p = w) and lowered stepwise back to zero
(shortening, p = s). Each step is held long enough (several time constants L/K) for the
muscle to reach the steady state that eq. 3 needs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._plotting import plot_doc
from .._validation import as_finite_array
from ..errors import ParameterError
from ..io.recording import Recording
from ..model import Muscle, as_muscle
from ..parameters import MuscleParameters
from ..signals import ACCELERATIONS, POSITIONS, VELOCITIES
from ..simulation import simulate

__all__ = ["StepProtocol", "stepwise_protocol", "simulate_protocol"]


@dataclass(frozen=True)
class StepProtocol:
    """A sampled stepwise load protocol.

    Attributes
    ----------
    t : numpy.ndarray
        Sample times in s (uniform, starting at 0).
    P_ext : numpy.ndarray
        External force in N at each sample (piecewise constant, steps on the grid).
    loads : numpy.ndarray
        The held loads in N, in order: the rest load, the rising levels, the falling levels
        and the rest load again.
    step_times : numpy.ndarray
        Times in s at which the load changes (one per step).
    step_duration : float
        Time each load is held, s.
    rate : float
        Sampling rate in Hz.
    """

    t: np.ndarray
    P_ext: np.ndarray
    loads: np.ndarray
    step_times: np.ndarray
    step_duration: float
    rate: float

    @property
    def n_steps(self) -> int:
        """Number of load steps (changes of P_ext)."""
        return int(self.step_times.size)

    def to_pandas(self):  # noqa: ANN201 - pandas is imported lazily
        """Table with columns ``t`` (s) and ``P_ext`` (N)."""
        import pandas as pd

        return pd.DataFrame({"t": self.t, "P_ext": self.P_ext})

    @plot_doc(panels="one", layout="shape (1, 1)")
    def plot(self, *, title: str | None = None, ax: Any = None, fig: Any = None):  # noqa: ANN201
        """Plot the load protocol ``P_ext`` (N) against time (s)."""
        from .._plotting import panels

        p = panels(1, 1, ax=ax, fig=fig, figsize=(8, 3))
        (a,) = p.flat
        a.step(self.t, self.P_ext, where="post")
        a.set_xlabel("Time [s]")
        a.set_ylabel("P_ext [N]")
        a.grid(True)
        return p.done(title, "Stepwise lengthening and shortening protocol")


def stepwise_protocol(
    levels: object = (5.0, 10.0, 15.0, 20.0, 25.0, 30.0),
    *,
    step_duration: float = 1.0,
    rate: float = 1000.0,
    rest_load: float = 0.0,
) -> StepProtocol:
    """Build ``P_ext`` for stepwise lengthening from the minimum to the maximum load and back.

    The load is held at ``rest_load`` for ``step_duration``, then at each of ``levels`` in
    increasing order, then at each level below the maximum in decreasing order, then at
    ``rest_load`` again: ``2 len(levels)`` steps, ``len(levels)`` of each kind of work.

    Parameters
    ----------
    levels : array_like of float
        Load levels in N, strictly increasing and above ``rest_load``. The default, six
        levels of 5 N, is the acceptance protocol.
    step_duration : float
        Time each load is held, s; ``step_duration * rate`` must be a whole number of
        samples so that every step falls on the grid.
    rate : float
        Sampling rate in Hz.
    rest_load : float
        Load of the initial and final state (the minimum length of the muscle), N.

    Returns
    -------
    StepProtocol

    Raises
    ------
    ParameterError
        If the levels are empty, not strictly increasing (non-monotonic loads), not above
        the rest load, or the step does not span a whole number of samples.
    """
    lv = as_finite_array(levels, "levels", ndim=1)
    if lv.size == 0:
        raise ParameterError("levels must hold at least one load level (N), got none")
    rest = float(as_finite_array(rest_load, "rest_load", ndim=0))
    bad = np.flatnonzero(np.diff(lv) <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise ParameterError(
            f"levels must be strictly increasing (non-monotonic loads): levels[{k}] = "
            f"{lv[k]:.6g} N does not exceed levels[{k - 1}] = {lv[k - 1]:.6g} N"
        )
    if lv[0] <= rest:
        raise ParameterError(
            f"levels[0] = {lv[0]:.6g} N must exceed rest_load = {rest:.6g} N (the minimum load)"
        )
    for name, value in (("step_duration", step_duration), ("rate", rate)):
        if not (np.isfinite(value) and value > 0):
            raise ParameterError(f"{name} must be finite and positive, got {value!r}")
    per_step = step_duration * rate
    n_per = int(round(per_step))
    if n_per < 2 or abs(per_step - n_per) > 1e-9 * per_step:
        raise ParameterError(
            f"step_duration * rate must be a whole number of at least 2 samples, got "
            f"{step_duration!r} s * {rate!r} Hz = {per_step!r}"
        )
    loads = np.concatenate([[rest], lv, lv[-2::-1], [rest]])
    P = np.repeat(loads, n_per)
    P = np.append(P, loads[-1])  # include the end point
    t = np.arange(P.size) / rate
    step_times = np.arange(1, loads.size) * n_per / rate
    return StepProtocol(t, P, loads, step_times, float(step_duration), float(rate))


def simulate_protocol(
    muscle: Muscle | MuscleParameters,
    protocol: StepProtocol,
    *,
    noise_sd: float = 2e-5,
    rng: int | np.random.Generator | None = None,
    derivatives: bool = False,
) -> Recording:
    """Simulate a load protocol on a muscle and return marker data as a recording.

    The muscle starts at rest under the first load (static state); the simulation is exact
    for the zero-order hold, on which the protocol's steps are exact.

    Parameters
    ----------
    muscle : Muscle or MuscleParameters
        The model (the "true" muscle).
    protocol : StepProtocol
        From :func:`stepwise_protocol`.
    noise_sd : float
        Standard deviation of white Gaussian marker noise in m (0.02 mm by default); 0 for
        noise-free markers.
    rng : int or numpy.random.Generator, optional
        Seed or generator for the noise.
    derivatives : bool
        Also store the exact (noise-free) velocities ``v0..v4`` (m/s) and accelerations
        ``a0..a4`` (m/s^2) of the simulation as extra columns.

    Returns
    -------
    Recording
        Columns ``x0..x4`` (m, from the unloaded state) and ``P_ext`` (N) in the CSV schema
        of DESIGN.md section 7; metadata give the noise level and the true parameters.
    """
    muscle = as_muscle(muscle)
    if not isinstance(protocol, StepProtocol):
        raise TypeError(f"protocol must be a StepProtocol, got {type(protocol).__name__}")
    if not (np.isfinite(noise_sd) and noise_sd >= 0):
        raise ParameterError(f"noise_sd must be finite and non-negative (m), got {noise_sd!r}")
    result = simulate(muscle, protocol.t, {"P_ext": protocol.P_ext}, initial_state="static")
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    columns: dict[str, np.ndarray] = {}
    for name in POSITIONS:
        x = result[name].copy()
        if noise_sd > 0:
            x += gen.normal(0.0, noise_sd, x.size)
        columns[name] = x
    columns["P_ext"] = protocol.P_ext.copy()
    if derivatives:
        for name in VELOCITIES + ACCELERATIONS:
            columns[name] = result[name].copy()
    p = muscle.params
    metadata = {
        "myochain": "identification protocol",
        "units": "SI",
        "noise_sd_m": repr(float(noise_sd)),
        "step_duration_s": repr(protocol.step_duration),
        "rate_Hz": repr(protocol.rate),
        "true_K": " ".join(repr(float(v)) for v in p.K),
        "true_L": " ".join(repr(float(v)) for v in p.L),
        "m": " ".join(repr(float(v)) for v in p.m),
    }
    return Recording(protocol.t.copy(), columns, metadata=metadata, source="simulated protocol")
