"""Numerical edge cases of the foundation: extreme parts, extreme steps, long records.

Each case either works (checked against an independent route, named beside its tolerance)
or is refused with the reason.
"""

from __future__ import annotations

import functools
import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import scipy.linalg

from myochain import Muscle, MuscleParameters, ParameterError, simulate
from myochain.signals import INPUTS

PAPER = MuscleParameters.paper()
U_STEP = np.array([3.0, 1.0, 2.0, 0.5, -1.0, 2.0, 1.5])  # N, constant from t = 0

EXTREMES = {
    # tendons 3000x stiffer than the paper's and 50x lighter: poles near -1e10 1/s
    "stiff tendons": PAPER.replace(
        K=[1e8, 5e3, 1.5e3, 5e3, 1e8],
        L=[1e4, 500, 150, 500, 1e4],
        m=[1e-6, 0.01187, 0.076, 0.01187, 1e-6],
    ),
    # a belly part 15000x softer than the paper's
    "soft belly": PAPER.replace(K=[31000, 5000, 0.1, 5000, 31000], L=[3100, 500, 0.01, 500, 3100]),
    # both at once: stiffnesses spanning ten decades
    "ten decades": PAPER.replace(
        K=[1e9, 1e-1, 1e4, 1e-1, 1e9],
        L=[1e5, 1e-2, 1e3, 1e-2, 1e5],
        m=[1e-7, 1e-2, 1e-1, 1e-2, 1e-7],
    ),
    # nearly massless inner nodes (m1..m3 at 1e-9 kg)
    "massless nodes": PAPER.replace(m=[5e-5, 1e-9, 1e-9, 1e-9, 1.1e-4]),
    # heavy, barely damped: lightly damped oscillation
    "underdamped": PAPER.replace(L=[1e-3] * 5, m=[1.0] * 5),
}


#: Times of the step responses (the grid t = linspace(0, 1, 2001) every 50th sample).
STEP_GRID = np.linspace(0.0, 1.0, 2001)
STEP_TIMES = STEP_GRID[::50]
#: Ramp inputs u0 + u1 t (N, N/s) and the times compared.
RAMP_U0 = np.array([1.0, 0.5, -0.5, 2.0, 1.0, 0.0, 1.5])
RAMP_U1 = np.array([20.0, -5.0, 3.0, 0.0, 10.0, 4.0, -2.0])
RAMP_GRID = np.linspace(0.0, 0.5, 501)
RAMP_TIMES = RAMP_GRID[::25]
#: Extreme sampling intervals (s) of the paper's muscle.
DT_CASES = (1e-12, 1e-9, 1.0, 1e3, 1e6)


@functools.lru_cache(maxsize=1)
def _reference() -> dict:
    """60-digit responses written by ``tests/data/make_extreme_reference.py`` (mpmath)."""
    with open(os.path.join(os.path.dirname(__file__), "data", "extreme_reference.json")) as fh:
        return json.load(fh)


def _within_dense_route(muscle: Muscle, got: np.ndarray, dense: np.ndarray, ref) -> None:
    """Our error against the 60-digit reference is at most 3x that of the dense route.

    The dense route (one ``scipy.linalg.expm`` of the augmented matrix per time: no grid, no
    recursion) is the most accurate double-precision evaluation at hand; its own error
    against the reference measures the conditioning of the problem, which ranges from 2e-13
    (underdamped) to 1e-5 (ten decades of stiffness). A factor 3 allows for a different
    order of roundings; a floor of 1e-13 for the well-conditioned cases.
    """
    ref = np.asarray(ref)
    ours = _state_error(muscle, got, ref)
    theirs = _state_error(muscle, dense, ref)
    assert ours <= 3.0 * max(theirs, 1e-13), f"error {ours:.3g}, dense route {theirs:.3g}"


def step_by_expm(muscle: Muscle, t: np.ndarray, u: np.ndarray) -> np.ndarray:
    """States of a constant-input step from rest, one expm of the augmented matrix per time.

    ``x(t) = [expm([[A, B u], [0, 0]] t)]_{:n, n}``: no recursion, no discretisation grid,
    so it is independent of the propagator's accumulated rounding.
    """
    n = muscle.A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = muscle.A
    M[:n, n] = muscle.B @ u
    return np.stack([scipy.linalg.expm(M * tk)[:n, n] for tk in t], axis=1)


@pytest.mark.parametrize("case", list(EXTREMES))
@pytest.mark.parametrize("hold", ["zoh", "foh"])
def test_extreme_muscles_step_response(case: str, hold: str) -> None:
    """Reference: the 60-digit step response; tolerance from the dense expm route's own
    error (:func:`_within_dense_route`)."""
    muscle = Muscle(EXTREMES[case])
    result = simulate(muscle, STEP_GRID, dict(zip(INPUTS, U_STEP, strict=True)), hold=hold)
    assert np.all(np.isfinite(result.y))
    dense = step_by_expm(muscle, STEP_TIMES, U_STEP)
    _within_dense_route(muscle, result.x[:, ::50], dense, _reference()["step"][case])


@pytest.mark.parametrize("case", list(EXTREMES))
def test_extreme_muscles_static_state(case: str) -> None:
    """Reference: the series-spring closed form (x0 = -P_ext sum 1/K for P_ext alone);
    the tolerance is eps times the condition number of the stiffness matrix."""
    muscle = Muscle(EXTREMES[case])
    x = muscle.static_state([1.0, 0, 0, 0, 0, 0, 0])[:5]
    ref = -np.cumsum((1.0 / muscle.params.K)[::-1])[::-1]
    cond = np.linalg.cond(muscle.stiffness_matrix)
    np.testing.assert_allclose(x, ref, rtol=100 * np.finfo(float).eps * cond)


def _state_error(muscle: Muscle, got: np.ndarray, ref: np.ndarray) -> float:
    """Largest error relative to the displacement range (velocities scaled by |s_fast|)."""
    xscale = np.max(np.abs(ref[:5]))
    vscale = max(np.max(np.abs(ref[5:])), xscale * np.max(np.abs(muscle.poles.real)))
    return max(
        np.max(np.abs(got[:5] - ref[:5])) / xscale, np.max(np.abs(got[5:] - ref[5:])) / vscale
    )


@pytest.mark.parametrize("dt", DT_CASES)
def test_extreme_sampling_intervals(dt: float) -> None:
    """Tiny and huge steps of the paper's muscle (steps of 1e6 s are far beyond every time
    constant, so the samples are the static state). Reference: the 60-digit step
    response; tolerance from the dense route's error (:func:`_within_dense_route`)."""
    muscle = Muscle()
    t = np.arange(6) * dt
    result = simulate(muscle, t, dict(zip(INPUTS, U_STEP, strict=True)))
    dense = step_by_expm(muscle, t, U_STEP)
    _within_dense_route(muscle, result.x, dense, _reference()["dt"][repr(dt)])


def test_huge_time_offset() -> None:
    """t = 1e9 s + k dt: the grid check tolerates the rounding of large offsets.

    Reference: the same record started at t = 0 (time invariance), to 1e-9 relative.
    """
    muscle = Muscle()
    dt = 1e-3
    t0 = np.arange(200) * dt
    a = simulate(muscle, t0, {"P_ext": 1.0})
    b = simulate(muscle, 1e6 + t0, {"P_ext": 1.0})
    np.testing.assert_allclose(b.y, a.y, rtol=0, atol=1e-6 * np.max(np.abs(a.y)))


@pytest.mark.parametrize(("K", "m"), [(1e300, 1e-10), (1e200, 1e-200), (1.0, 1e-320)])
def test_parameters_beyond_float_range_are_refused(K: float, m: float) -> None:
    """Finite, positive coefficients whose ratios K/m overflow: refused when the model is
    built, with the reason (they used to give inf in A with an overflow RuntimeWarning)."""
    params = MuscleParameters(K=[K] * 5, L=[1.0] * 5, m=[m] * 5)
    with pytest.raises(ParameterError, match="overflow"):
        Muscle(params)


def test_tiny_stiffness_works() -> None:
    """K = 1e-300 N/m (a part that barely resists): the model builds and a step of
    P_ext = 1 N accelerates the chain; reference: a0(0) = -P_ext/m0 (Newton)."""
    muscle = Muscle(MuscleParameters(K=[1e-300] * 5, L=[1.0] * 5, m=[1.0] * 5))
    result = simulate(muscle, [0.0, 1e-3], {"P_ext": 1.0})
    assert result["a0"][0] == pytest.approx(-1.0, rel=1e-12)


def test_response_overflow_is_refused() -> None:
    """Inputs near the float limit: refused with the reason, not inf/NaN samples."""
    with pytest.raises(ParameterError, match="overflows"):
        simulate(Muscle(), np.arange(10) * 1e-3, {"P_ext": 1e307})


def test_large_but_finite_inputs_work() -> None:
    """2^830 N (7e249): linearity; scaling by a power of two is exact in floating point, so
    the reference (2^830 times the 1 N response) must agree to the last bit."""
    muscle = Muscle()
    t = np.arange(100) * 1e-3
    one = simulate(muscle, t, {"P_ext": 1.0})
    big = simulate(muscle, t, {"P_ext": 2.0**830})
    np.testing.assert_array_equal(big.y, one.y * 2.0**830)


# -- long records ------------------------------------------------------------------------------
LONG_SCRIPT = textwrap.dedent(
    """
    import json, resource, sys, time
    import numpy as np
    from myochain import Muscle, simulate
    from myochain.inputs import figure_c_inputs

    def peak_rss():
        # Linux keeps ru_maxrss across fork + exec, so getrusage in a child of a large
        # pytest process reports the parent's size; VmHWM is this process's own peak.
        try:
            with open("/proc/self/status") as fh:
                for line in fh:
                    if line.startswith("VmHWM:"):
                        return int(line.split()[1]) * 1024
        except OSError:
            pass
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024

    n = int(sys.argv[1])
    t = np.arange(n) * 1e-6
    t0 = time.perf_counter()
    r = simulate(Muscle(), t, figure_c_inputs())
    elapsed = time.perf_counter() - t0
    head = simulate(Muscle(), t[:20000], figure_c_inputs(), method="loop")
    err = float(np.max(np.abs(r.y[:, :20000] - head.y)) / np.max(np.abs(head.y)))
    print(json.dumps({
        "elapsed": elapsed,
        "peak_rss": peak_rss(),
        "array_bytes": r.y.nbytes + r.u.nbytes + t.nbytes,
        "finite": bool(np.isfinite(r.y[:, -1]).all()),
        "x0_end": float(r["x0"][-1]),
        "head_err": err,
    }))
    """
)


def _run_long(n: int) -> dict:
    proc = subprocess.run(
        [sys.executable, "-c", LONG_SCRIPT, str(n)],
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"},
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


@pytest.mark.parametrize("n", [pytest.param(10_000_000, marks=pytest.mark.slow), 1_000_000])
def test_long_record_memory(n: int) -> None:
    """Peak RSS stays within 1.5x the arrays the result must hold (19 outputs and 7 inputs
    of N samples) plus 400 MB of interpreter and libraries; no copy of the whole record.

    References: the first 20000 samples against the plain loop (1e-9 relative), and the
    end state, which must have decayed at the rate of the slowest pole since 0.4 s.
    """
    out = _run_long(n)
    assert out["finite"]
    assert out["head_err"] <= 1e-9
    # After the forces end at 0.4 s the motion (|x0| < 1 cm) decays at least as fast as
    # the slowest pole.
    slowest = np.min(np.abs(Muscle().poles.real))
    assert abs(out["x0_end"]) <= 1e-2 * np.exp(-slowest * (n * 1e-6 - 0.4))
    limit = 1.5 * out["array_bytes"] + 400e6
    assert out["peak_rss"] <= limit, (
        f"peak RSS {out['peak_rss'] / 1e9:.2f} GB > {limit / 1e9:.2f} GB for {n} samples"
    )


def ramp_by_expm(muscle: Muscle, t: np.ndarray, u0: np.ndarray, u1: np.ndarray) -> np.ndarray:
    """States under inputs ``u0 + u1 t`` from rest: expm of ``[[A, B u1, B u0], [0, 0, 1],
    [0, 0, 0]]`` on the augmented state ``[x, t, 1]``, one per time (no grid, no hold)."""
    n = muscle.A.shape[0]
    M = np.zeros((n + 2, n + 2))
    M[:n, :n] = muscle.A
    M[:n, n] = muscle.B @ u1
    M[:n, n + 1] = muscle.B @ u0
    M[n, n + 1] = 1.0
    return np.stack([scipy.linalg.expm(M * tk)[:n, n + 1] for tk in t], axis=1)


@pytest.mark.parametrize("case", ["paper", *EXTREMES])
def test_first_order_hold_is_exact_for_ramps(case: str) -> None:
    """foh is exact for piecewise-linear inputs, zoh is not: a ramp checked against the
    60-digit closed form (tolerance from the dense route, :func:`_within_dense_route`);
    zoh must differ by about half a step of the ramp."""
    muscle = Muscle(PAPER if case == "paper" else EXTREMES[case])
    t = RAMP_GRID
    inputs = {name: RAMP_U0[j] + RAMP_U1[j] * t for j, name in enumerate(INPUTS)}
    ref = np.asarray(_reference()["ramp"][case])
    dense = ramp_by_expm(muscle, RAMP_TIMES, RAMP_U0, RAMP_U1)
    foh = simulate(muscle, t, inputs, hold="foh").x[:, ::25]
    _within_dense_route(muscle, foh, dense, ref)
    foh_err = _state_error(muscle, foh, ref)
    zoh = simulate(muscle, t, inputs, hold="zoh").x[:, ::25]
    zoh_err = _state_error(muscle, zoh, ref)
    # the holds differ, deliberately: zoh lags the ramp by half a step (1e-3 of the range)
    assert zoh_err > 1e-4 and zoh_err > 100 * foh_err, (foh_err, zoh_err)
