"""Exact simulation of the muscle for sampled inputs (forward dynamics, figure C)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, Literal

import control
import numpy as np

from ._blas import single_thread_blas
from ._plotting import plot_doc
from ._validation import as_finite_array, check_choice, check_time_grid
from .discretization import Discretization, Hold, discretize
from .errors import ParameterError, ParameterTypeError, SignalNameError
from .model import Muscle, as_muscle
from .parameters import MuscleParameters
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


#: Samples per block when derived outputs are filled in (keeps the work in cache).
_FILL_BLOCK = 1 << 12
#: Largest output magnitude the overflow check lets through unevaluated.
_SAFE = 1e300


class _Outputs:
    """The 19 outputs of a simulation, with the rows past the states filled on first use.

    ``Y`` (19 x N, one row per output) holds the ten states from the start; a derived row
    (acceleration or force) is ``C[r] x + D[r] u``, evaluated when it is first read. Memory
    the caller never reads is never touched.
    """

    def __init__(self, Y: np.ndarray, filled: int, C: np.ndarray, D: np.ndarray, U: np.ndarray):
        self.Y = Y
        self.filled = np.zeros(Y.shape[0], dtype=bool)
        self.filled[:filled] = True
        self.C, self.D, self.U = C, D, U

    def rows(self, rows: list[int]) -> None:
        """Fill the given rows of ``Y`` (no-op for those already filled)."""
        todo = [r for r in rows if not self.filled[r]]
        if not todo:
            return
        nx = self.C.shape[1]
        Cs, Ds = self.C[todo], self.D[todo]
        X, U, Y = self.Y[:nx], self.U, self.Y
        N = Y.shape[1]
        with single_thread_blas(), np.errstate(over="ignore", invalid="ignore"):
            for a in range(0, N, _FILL_BLOCK):
                b = min(N, a + _FILL_BLOCK)
                block = Cs @ X[:, a:b]
                block += Ds @ U[:, a:b]
                for i, r in enumerate(todo):
                    Y[r, a:b] = block[i]
        self.filled[todo] = True

    def all(self) -> np.ndarray:
        """``Y`` with every row filled."""
        self.rows(list(range(self.Y.shape[0])))
        return self.Y


class SimulationResult(control.TimeResponseData):
    """Response of the muscle: time, the seven inputs, the ten states and 19 outputs.

    A :class:`control.TimeResponseData` with named access: ``result["x0"]`` returns any
    input, state or output by name (SI units, see :func:`myochain.signals.unit_of`).
    Arrays are one row per signal, ``(n_signals, N)``. The states are computed by
    :func:`simulate`; the derived outputs (accelerations and forces) are evaluated from
    them the first time they are read (``result.y``, ``result.outputs``,
    ``result["F_or"]``, :meth:`to_pandas`, :meth:`plot`), with the same values.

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
        Y: np.ndarray,
        *,
        muscle: Muscle,
        hold: str,
        filled: int = len(OUTPUTS),
        title: str = "Muscle response",
    ) -> None:
        nx = len(STATES)
        # TimeResponseData copies its arrays; hand it the first two samples to validate
        # shapes and labels, then adopt the full arrays without a copy.
        head = np.zeros((Y.shape[0], 2))
        head[:nx] = Y[:nx, :2]
        super().__init__(
            t[:2],
            head,
            head[:nx],
            U[:, :2],
            issiso=False,
            output_labels=list(OUTPUTS),
            state_labels=list(STATES),
            input_labels=list(INPUTS),
            title=title,
            sysname="muscle",
        )
        self._outputs = _Outputs(Y, filled, muscle.C, muscle.D, U)
        self.t, self.x, self.u = t, Y[:nx], U
        self.muscle = muscle
        self.hold = hold
        self._index: dict[str, tuple[str, int]] = {}
        for i, n in enumerate(INPUTS):
            self._index[n] = ("u", i)
        for i, n in enumerate(OUTPUTS):
            self._index[n] = ("y", i)

    @property
    def y(self) -> np.ndarray:  # type: ignore[override]
        """The 19 outputs, one row each (19 x N, SI units); derived rows filled on first use."""
        outputs = self.__dict__.get("_outputs")
        return self.__dict__["_y_head"] if outputs is None else outputs.all()

    @y.setter
    def y(self, value: np.ndarray) -> None:
        if "_outputs" in self.__dict__:
            raise AttributeError("the outputs of a simulation are read-only")
        self.__dict__["_y_head"] = value  # TimeResponseData's validation copy

    @property
    def names(self) -> tuple[str, ...]:
        """All signal names: inputs, then outputs (which include the states)."""
        return INPUTS + OUTPUTS

    def signal(self, name: str) -> np.ndarray:
        """One named signal as a 1-D array (SI units).

        Parameters
        ----------
        name : str
            An input (``P_ext``, ``P11``...) or output (``x0``, ``a2``, ``F_or``...) name.

        Returns
        -------
        numpy.ndarray, shape (N,)
            The samples.

        Raises
        ------
        SignalNameError
            If the name is unknown.
        """
        try:
            kind, i = self._index[name]
        except (KeyError, TypeError):
            raise SignalNameError(
                f"unknown signal {name!r}; expected one of {list(self.names)}"
            ) from None
        if kind == "u":
            return self.u[i]
        self._outputs.rows([i])
        return self._outputs.Y[i]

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

    @plot_doc(panels="one per entry of signals, four by default", layout="shape (n_panels, 1)")
    def plot(  # noqa: ANN201
        self,
        signals: Mapping[str, list[str]] | None = None,
        *,
        title: str | None = None,
        ax: Any = None,
        fig: Any = None,
    ):
        """Plot the response in the layout of the paper's figure C.

        Parameters
        ----------
        signals : mapping of str to list of str, optional
            Panel title to signal names; default: displacements, velocities, internal
            forces and tendon forces.
        """
        from ._plotting import panels

        if signals is None:
            signals = {
                "Displacements": list(STATES[:5]),
                "Velocities": list(STATES[5:]),
                "Internal forces": list(INPUTS[1:]),
                "Tendon and junction forces": ["P_ten_in", "P_ten_or", "F_ins", "F_or"],
            }
        p = panels(len(signals), 1, ax=ax, fig=fig, sharex=True, figsize=(8, 2.4 * len(signals)))
        for a, (panel, names) in zip(p.flat, signals.items(), strict=True):
            units = {unit_of(n) for n in names}
            for n in names:
                style = "--" if n in ("P12", "P22", "P32") else "-"
                a.plot(self.t, self.signal(n), style, label=n)
            a.set_ylabel(f"{panel} [{', '.join(sorted(units))}]")
            a.grid(True)
            a.legend(loc="upper right", fontsize="small", ncol=2)
        p.flat[-1].set_xlabel("Time [s]")
        return p.done(title, self.title)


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
    muscle: Muscle | MuscleParameters,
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
    muscle : Muscle or MuscleParameters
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
        With ``"zoh"`` the accelerations and forces at a sample are those just after the
        input takes its value there: for an input that is really smooth they differ from
        the smooth input's by about ``B du/dt dt`` (a load rising by 10 N/s on the
        paper's muscle at dt = 1e-5 s: 2.0 m/s^2 on a0, next to its 0.05 g mass), so
        simulate such inputs with ``"foh"``.
    initial_state : None, "static", mapping or array_like of 10, optional
        Initial ``x0..x4`` (m) and ``v0..v4`` (m/s); zero by default; ``"static"`` starts
        at the equilibrium for the inputs at ``t[0]``.
    method : {"fast", "loop"}
        ``"fast"``: the block recursion of :mod:`myochain.recursion`; ``"loop"``: a plain
        Python loop (for checks).

    Returns
    -------
    SimulationResult

    Raises
    ------
    TypeError
        If ``muscle`` is not a :class:`Muscle` or :class:`MuscleParameters`, or an input
        is not numeric.
    TimeGridError
        If ``t`` is not uniformly sampled and increasing.
    SignalNameError
        If an input name is unknown.
    ParameterError
        If an input is not finite or has the wrong length, or the response overflows.
    """
    muscle = as_muscle(muscle)
    check_choice(hold, "hold", ("zoh", "foh"))
    check_choice(method, "method", ("fast", "loop"))
    t, dt = check_time_grid(t)
    t = t.copy()  # the result's own time vector
    U = collect_inputs(t, inputs)
    x0 = _initial_state(muscle, initial_state, U[:, 0])
    nx = len(STATES)
    # One row per output; only the states are written here, the other rows when read.
    Y = np.empty((len(OUTPUTS), t.size))
    with np.errstate(over="ignore", invalid="ignore"):
        if method == "fast":
            propagator(muscle, dt, hold).run(x0, U, out=Y[:nx])
        else:
            Y[:nx] = propagate_loop(discretization(muscle, dt, hold), x0, U)
    safe = _derived_finite(muscle, Y[:nx], U)
    result = SimulationResult(t, U, Y, muscle=muscle, hold=hold, filled=nx)
    if not safe:  # the bound cannot rule out an overflow: evaluate every output and check
        with np.errstate(over="ignore", invalid="ignore"):
            finite = bool(np.isfinite(result.y).all())
        if not finite:
            raise _overflow(U)
    return result


def _overflow(U: np.ndarray) -> ParameterError:
    return ParameterError(
        "the response overflows the floating-point range; inputs or initial_state "
        f"are too large (largest input {max(-U.min(), U.max()):.3g} N)"
    )


def _derived_finite(muscle: Muscle, X: np.ndarray, U: np.ndarray) -> bool:
    """Whether the derived outputs ``C x + D u`` are surely finite, from the signal sizes.

    One pass over the states and one over the inputs (sums of squares, no temporaries):
    with ``r = sqrt(sum x^2)`` per signal, ``|C| r_x + |D| r_u`` bounds every derived
    output. False when the bound cannot decide (states not finite, or so large that the
    bound overflows): then the caller evaluates the outputs and checks them.
    """
    with np.errstate(over="ignore", invalid="ignore"):
        rx = np.sqrt(np.einsum("ij,ij->i", X, X))
        ru = np.sqrt(np.einsum("ij,ij->i", U, U))
        nx = X.shape[0]
        bound = np.abs(muscle.C[nx:]) @ rx + np.abs(muscle.D[nx:]) @ ru
    return bool(np.all(bound < _SAFE))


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
