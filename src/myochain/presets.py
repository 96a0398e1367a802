"""Ready-made scenarios of the paper."""

from __future__ import annotations

from typing import Any

import numpy as np

from .discretization import Hold
from .inputs import FIGURE_C_T_END, figure_c_inputs
from .io.recording import Recording
from .model import Muscle, as_muscle
from .parameters import MuscleParameters
from .signals import NODAL_FORCES
from .simulation import SimulationResult, simulate

__all__ = ["figure_c", "figure_c_recording", "PRESETS"]

#: Names of the presets known to the command line.
PRESETS = ("figure-c",)


def figure_c(
    dt: float = 1e-5,
    t_end: float = FIGURE_C_T_END,
    *,
    params: MuscleParameters | Muscle | None = None,
    hold: Hold = "zoh",
) -> SimulationResult:
    """Simulate the paper's figure C: the inputs of DESIGN.md section 2 on the muscle.

    Parameters
    ----------
    dt : float
        Sampling interval in s. The default 1e-5 s puts the first switching time
        (1e-5 s) on the grid, so that the zero-order hold is exact for every step.
    t_end : float
        End time in s (0.5 s in the paper).
    params : MuscleParameters or Muscle, optional
        The model; the paper's coefficients by default.
    hold : {"zoh", "foh"}
        Input hold.

    Returns
    -------
    SimulationResult
        Every input, state and output on the grid ``0, dt, ..., t_end``.
    """
    from ._validation import as_finite_array
    from .errors import ParameterError

    dt = float(as_finite_array(dt, "dt", ndim=0))
    t_end = float(as_finite_array(t_end, "t_end", ndim=0))
    if dt <= 0:
        raise ParameterError(f"dt must be positive (s), got {dt!r}")
    if t_end < dt:
        raise ParameterError(f"t_end ({t_end!r} s) must be at least dt ({dt!r} s)")
    muscle = Muscle() if params is None else as_muscle(params, "params")
    n = int(round(t_end / dt))
    t = np.arange(n + 1) * dt
    result = simulate(muscle, t, figure_c_inputs(), hold=hold)
    result.title = "Figure C: muscle model response"
    return result


#: Marker noise of :func:`figure_c_recording`, m (0.02 mm).
RECORDING_NOISE_SD = 2e-5
#: Decimation of the 1e-5 s figure-C simulation to 1 kHz.
RECORDING_DECIMATE = 100


def figure_c_recording(
    result: Any,
    rng: np.random.Generator,
    noise_sd: float = RECORDING_NOISE_SD,
    step: int = RECORDING_DECIMATE,
) -> tuple[Recording, dict[str, np.ndarray]]:
    """A noisy 1 kHz recording of a figure-C simulation and the true forces on its grid.

    Parameters
    ----------
    result : SimulationResult
        Figure-C simulation (e.g. at dt = 1e-5 s).
    rng : numpy.random.Generator
        Source of the marker noise.
    noise_sd : float
        Marker noise sd in m.
    step : int
        Keep every ``step``-th sample.

    Returns
    -------
    Recording
        ``t, x0..x4, P_ext``.
    dict
        True ``f1..f4`` and element forces ``P11..P32``, ``P1..P3`` (N) at the samples.
    """
    t = result.t[::step]
    cols = {
        f"x{k}": result[f"x{k}"][::step] + noise_sd * rng.standard_normal(t.size) for k in range(5)
    }
    cols["P_ext"] = result["P_ext"][::step]
    U = result.u[:, ::step]
    f = result.muscle.nodal_force_matrix @ U
    truth = {n: f[i] for i, n in enumerate(NODAL_FORCES)}
    for i, n in enumerate(("P11", "P12", "P21", "P22", "P31", "P32")):
        truth[n] = U[1 + i]
    truth["P2"] = truth["P21"]
    truth["P1"], truth["P3"] = truth["P11"], truth["P31"]
    rec = Recording(t, cols, metadata={"source": "figure C, 1 kHz, noise 0.02 mm"})
    return rec, truth
