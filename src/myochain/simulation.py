"""Exact simulation of the muscle for sampled inputs (forward dynamics, figure C)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, Literal

import control
import numpy as np

from ._validation import as_finite_array, check_choice, check_time_grid
from .discretization import Discretization, Hold, discretize
from .errors import ParameterError, ParameterTypeError, SignalNameError
from .model import Muscle
from .recursion import BlockPropagator, propagate_loop
from .signals import INPUTS, OUTPUTS, STATES, unit_of

__all__ = ["simulate", "SimulationResult", "collect_inputs", "INPUT_ALIASES"]

#: Reduced-model input names accepted by :func:`simulate`, with the full inputs they set.
INPUT_ALIASES: dict[str, tuple[str, str]] = {
    "P1": ("P11", "P12"),
    "P2": ("P21", "P22"),
    "P3": ("P31", "P32"),
}

InputValue = float | np.ndarray | Callable[[np.ndarray], Any]


class SimulationResult(control.TimeResponseData):
    """Response of the muscle: time, the seven inputs, the ten states and 19 outputs.

    A :class:`control.TimeResponseData` with named access: ``result["x0"]`` returns any
    input, state or output by name (SI units, see :func:`myochain.signals.unit_of`).

    Attributes
    ----------
    hold : str
        The input hold the simulation was exact for.
    muscle : Muscle
        The simulated model.
    """

    def __init__(
        self,
        t: np.ndarray,
        U: np.ndarray,
        X: np.ndarray,
        Y: np.ndarray,
        *,
        muscle: Muscle,
        hold: str,
        title: str = "Muscle response",
    ) -> None:
        # TimeResponseData copies its arrays; hand it the first two samples to validate
        # shapes and labels, then adopt the full arrays without a copy.
        super().__init__(
            t[:2],
            Y[:, :2],
            X[:, :2],
            U[:, :2],
            issiso=False,
            output_labels=list(OUTPUTS),
            state_labels=list(STATES),
            input_labels=list(INPUTS),
            title=title,
            sysname="muscle",
        )
        self.t, self.y, self.x, self.u = t, Y, X, U
        self.muscle = muscle
        self.hold = hold
        self._index: dict[str, tuple[str, int]] = {}
        for i, n in enumerate(INPUTS):
            self._index[n] = ("u", i)
        for i, n in enumerate(OUTPUTS):
            self._index[n] = ("y", i)

    @property
    def names(self) -> tuple[str, ...]:
        """All signal names: inputs, then outputs (which include the states)."""
        return INPUTS + OUTPUTS

    def signal(self, name: str) -> np.ndarray:
        """One named signal as a 1-D array (SI units)."""
        try:
            kind, i = self._index[name]
        except (KeyError, TypeError):
            raise SignalNameError(
                f"unknown signal {name!r}; expected one of {list(self.names)}"
            ) from None
        data = self.u if kind == "u" else self.y
        return data[i]

    def __getitem__(self, key: Any) -> Any:
        if isinstance(key, str):
            return self.signal(key)
        return super().__getitem__(key)

    def to_pandas(self):  # noqa: ANN201 - pandas is imported lazily
        """Table with a ``t`` column (s) and one column per input and output (SI)."""
        import pandas as pd

        data = {"t": self.t}
        for name in self.names:
            data[name] = self.signal(name)
        return pd.DataFrame(data)

    def plot(self, signals: Mapping[str, list[str]] | None = None, *, title: str | None = None):  # noqa: ANN201
        """Plot the response in the layout of the paper's figure C.

        Parameters
        ----------
        signals : mapping of str to list of str, optional
            Panel title to signal names; default: displacements, velocities, internal
            forces and tendon forces.
        title : str, optional
            Figure title.

        Returns
        -------
        matplotlib.figure.Figure
        """
        import matplotlib.pyplot as plt

        if signals is None:
            signals = {
                "Displacements": list(STATES[:5]),
                "Velocities": list(STATES[5:]),
                "Internal forces": list(INPUTS[1:]),
                "Tendon and junction forces": ["P_ten_in", "P_ten_or", "F_ins", "F_or"],
            }
        fig, axes = plt.subplots(len(signals), 1, sharex=True, figsize=(8, 2.4 * len(signals)))
        axes = np.atleast_1d(axes)
        for ax, (panel, names) in zip(axes, signals.items(), strict=True):
            units = {unit_of(n) for n in names}
            for n in names:
                style = "--" if n in ("P12", "P22", "P32") else "-"
                ax.plot(self.t, self.signal(n), style, label=n)
            ax.set_ylabel(f"{panel} [{', '.join(sorted(units))}]")
            ax.grid(True)
            ax.legend(loc="upper right", fontsize="small", ncol=2)
        axes[-1].set_xlabel("Time [s]")
        fig.suptitle(title or self.title)
        fig.tight_layout()
        return fig


def collect_inputs(t: np.ndarray, inputs: Mapping[str, InputValue] | None) -> np.ndarray:
    """Evaluate named inputs on ``t`` into a 7 x N array in the order of ``INPUTS`` (N).

    Names are those of eq. 6 (``P_ext, P11..P32``) or the reduced aliases ``P1, P2, P3``
    (which set both forces of a part). Missing inputs are zero.

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Sample times in s.
    inputs : mapping of str to array, scalar or callable, or None
        Named inputs (see :func:`simulate`).

    Returns
    -------
    numpy.ndarray, shape (7, N)
        The inputs ``P_ext, P11..P32`` in N.
    """
    N = t.size
    U = np.zeros((len(INPUTS), N))
    if inputs is None:
        return U
    if not hasattr(inputs, "keys"):
        raise ParameterTypeError(
            f"inputs must be a mapping of input names to values, got {type(inputs).__name__}"
        )
    given: dict[str, str] = {}
    for name in inputs.keys():  # noqa: SIM118 - DataFrames iterate like mappings here
        if name in INPUT_ALIASES:
            targets = INPUT_ALIASES[name]
        elif name in INPUTS:
            targets = (name,)
        else:
            raise SignalNameError(
                f"unknown input {name!r}; expected one of {list(INPUTS)} or {list(INPUT_ALIASES)}"
            )
        for target in targets:
            if target in given:
                raise SignalNameError(
                    f"input {target!r} is set twice (by {given[target]!r} and {name!r})"
                )
            given[target] = name
        value = inputs[name]
        if callable(value):
            value = value(t)
        arr = as_finite_array(value, f"inputs[{name!r}]")
        if arr.ndim == 0:
            arr = np.full(N, float(arr))
        elif arr.shape != (N,):
            raise ParameterError(
                f"inputs[{name!r}] must be a scalar or have shape ({N},), got {arr.shape}"
            )
        for target in targets:
            U[INPUTS.index(target)] = arr
    return U


def _initial_state(muscle: Muscle, initial_state: object, u0: np.ndarray) -> np.ndarray:
    if initial_state is None:
        return np.zeros(len(STATES))
    if isinstance(initial_state, str):
        if initial_state != "static":
            raise ParameterError(
                f"initial_state must be 'static', a mapping or 10 values, got {initial_state!r}"
            )
        return muscle.static_state(u0)
    if hasattr(initial_state, "keys"):
        x0 = np.zeros(len(STATES))
        for name in initial_state.keys():
            if name not in STATES:
                raise SignalNameError(
                    f"unknown state {name!r} in initial_state; expected {list(STATES)}"
                )
            x0[STATES.index(name)] = as_finite_array(
                initial_state[name], f"initial_state[{name!r}]", ndim=0
            )
        return x0
    return as_finite_array(initial_state, "initial_state", shape=(len(STATES),))


def simulate(
    muscle: Muscle,
    t: object,
    inputs: Mapping[str, InputValue] | None = None,
    *,
    hold: Hold = "zoh",
    initial_state: object = None,
    method: Literal["fast", "loop"] = "fast",
) -> SimulationResult:
    """Simulate the muscle exactly for sampled inputs.

    Parameters
    ----------
    muscle : Muscle
        The model.
    t : array_like, shape (N,)
        Uniformly spaced, increasing sample times in s.
    inputs : mapping, optional
        Input name to value: an array of N samples, a scalar, or a callable of ``t``. Names
        are ``P_ext, P11, P12, P21, P22, P31, P32`` (N) or the aliases ``P1, P2, P3`` of
        the reduced models; missing inputs are zero.
    hold : {"zoh", "foh"}
        How the samples are joined: zero-order hold (piecewise constant, exact for steps
        on the grid) or first-order hold (piecewise linear, the convention of
        :func:`control.forced_response`). The simulation is exact for the chosen hold.
    initial_state : None, "static", mapping or array_like of 10, optional
        Initial ``x0..x4`` (m) and ``v0..v4`` (m/s); zero by default; ``"static"`` starts
        at the equilibrium for the inputs at ``t[0]``.
    method : {"fast", "loop"}
        ``"fast"``: the stable Schur recursion (:mod:`myochain.recursion`); ``"loop"``: a
        plain Python loop (for checks).

    Returns
    -------
    SimulationResult

    Raises
    ------
    TypeError
        If ``muscle`` is not a :class:`Muscle` or an input is not numeric.
    TimeGridError
        If ``t`` is not uniformly sampled and increasing.
    SignalNameError
        If an input name is unknown.
    ParameterError
        If an input is not finite or has the wrong length, or the response overflows.
    """
    if not isinstance(muscle, Muscle):
        raise ParameterTypeError(f"muscle must be a Muscle, got {type(muscle).__name__}")
    check_choice(hold, "hold", ("zoh", "foh"))
    check_choice(method, "method", ("fast", "loop"))
    t, dt = check_time_grid(t)
    U = collect_inputs(t, inputs)
    x0 = _initial_state(muscle, initial_state, U[:, 0])
    nx = len(STATES)
    with np.errstate(over="ignore", invalid="ignore"):
        if method == "fast":
            Y = propagator(muscle, dt, hold).run(x0, U, C=muscle.C, D=muscle.D)
        else:
            X = propagate_loop(discretization(muscle, dt, hold), x0, U)
            Y = muscle.C @ X + muscle.D @ U
        finite = np.isfinite(Y.sum()) or np.isfinite(Y).all()
    if not finite:
        raise ParameterError(
            "the response overflows the floating-point range; inputs or initial_state "
            f"are too large (largest input {np.abs(U).max():.3g} N)"
        )
    X = Y[:nx]  # the first ten outputs are the states
    return SimulationResult(t, U, X, Y, muscle=muscle, hold=hold)


def discretization(muscle: Muscle, dt: float, hold: Hold) -> Discretization:
    """Cached exact discretisation of ``muscle`` for ``dt`` (s) and ``hold``."""
    cache = muscle.__dict__.setdefault("_disc_cache", {})
    key = (float(dt), hold)
    if key not in cache:
        cache[key] = discretize(muscle.A, muscle.B, dt, hold)
    return cache[key]


def propagator(muscle: Muscle, dt: float, hold: Hold) -> BlockPropagator:
    """Cached Schur propagator of ``muscle`` for ``dt`` (s) and ``hold``."""
    cache = muscle.__dict__.setdefault("_prop_cache", {})
    key = (float(dt), hold)
    if key not in cache:
        cache[key] = BlockPropagator(discretization(muscle, dt, hold))
    return cache[key]
