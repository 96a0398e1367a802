"""Ready-made scenarios of the paper."""

from __future__ import annotations

import numpy as np

from .discretize import Hold
from .inputs import FIGURE_C_T_END, figure_c_inputs
from .model import Muscle
from .parameters import MuscleParameters
from .simulate import SimulationResult, simulate

__all__ = ["figure_c", "PRESETS"]

#: Names of the presets known to the command line.
PRESETS = ("figure-c",)


def figure_c(
    dt: float = 1e-5,
    t_end: float = FIGURE_C_T_END,
    *,
    params: MuscleParameters | None = None,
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
    params : MuscleParameters, optional
        The paper's coefficients by default.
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
    muscle = Muscle(params)
    n = int(round(t_end / dt))
    t = np.arange(n + 1) * dt
    result = simulate(muscle, t, figure_c_inputs(), hold=hold)
    result.title = "Figure C: muscle model response"
    return result
