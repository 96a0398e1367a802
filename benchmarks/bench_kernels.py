"""Benchmark: P_p and P_a of eqs. 8-9 by exact recursion against direct sampled convolution.

For N = 1e5 samples (dt = 1e-6 s, a smooth protocol simulated with a first-order hold)
this times

* ``myochain.analysis.passive_component`` / ``active_component`` (exact discretisation of
  the clamped subsystem, O(N) recursion), and
* the obvious alternative: sample the kernels of eqs. 8-9 on the grid and convolve
  (``scipy.signal.fftconvolve``, O(N log N)), trapezoidal weights,

and reports each one's error against the state-space truth: ``P_a`` from the clamped
subsystem driven by the forces in ``control.forced_response``, and ``P_p = P_ext + P_a``
(eq. 7, line 1) with ``P_ext`` from the exact full-model simulation.

Run: ``python benchmarks/bench_kernels.py``.
"""

from __future__ import annotations

import time

import control
import numpy as np
import scipy.signal

from myochain import Muscle, simulate
from myochain.analysis import (
    ConvolutionKernels,
    active_component,
    clamped_system,
    passive_component,
)
from myochain.analysis.protocols import smooth_protocol


def best_of(fn, repeat: int = 3) -> tuple[float, np.ndarray]:
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def sampled_convolution(k: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    """Trapezoidal rule for int_0^t k(t - tau) u(tau) dtau on the grid, by FFT."""
    y = scipy.signal.fftconvolve(k, u)[: u.size]
    return dt * (y - 0.5 * k * u[0] - 0.5 * k[0] * u)


def main() -> None:
    muscle = Muscle()
    kern = ConvolutionKernels.from_muscle(muscle)
    N = 100_000
    dt = 1e-6
    t = np.arange(N) * dt
    inputs = smooth_protocol(t)
    forces = {k: v for k, v in inputs.items() if k != "P_ext"}
    rec = simulate(muscle, t, inputs, hold="foh")
    x0, v0, a0 = rec["x0"], rec["v0"], rec["a0"]

    # State-space truth: the clamped subsystem driven by the element forces through
    # python-control (an independent implementation, exact for their first-order hold)
    # gives -P_a; then P_p = P_ext + P_a (eq. 7, line 1) with P_ext of the exact
    # full-model simulation.
    sys = clamped_system(muscle)
    U = np.zeros((sys.ninputs, N))
    for j, name in enumerate(("P11", "P12", "P21", "P22", "P31", "P32")):
        U[3 + j] = inputs["P2"] if name in ("P21", "P22") else inputs[name]
    t0 = time.perf_counter()
    Pa_true = -control.forced_response(sys, T=t, U=U).outputs[sys.output_labels.index("P_ext")]
    t_ctrl = time.perf_counter() - t0
    Pp_true = rec["P_ext"] + Pa_true

    t_rec_p, Pp = best_of(lambda: passive_component(kern, t, x0, v0, a0))
    t_rec_a, Pa = best_of(lambda: active_component(kern, t, forces, hold="foh"))

    def direct_p() -> np.ndarray:
        A0, A1, A2 = kern.A
        return A2 * a0 + A1 * v0 + A0 * x0 + sampled_convolution(kern("x0", t), x0, dt)

    def direct_a() -> np.ndarray:
        total = np.zeros(N)
        for name, f in forces.items():
            total += sampled_convolution(kern(name, t), f, dt)
        return total

    t_dir_p, Pp_dir = best_of(direct_p)
    t_dir_a, Pa_dir = best_of(direct_a)

    def rel(a: np.ndarray, ref: np.ndarray) -> float:
        return float(np.max(np.abs(a - ref)) / np.max(np.abs(ref)))

    print(
        f"N = {N}, dt = {dt:g} s; poles of the clamped subsystem down to {kern.poles.real.min():.3g} 1/s"
    )
    print(f"state-space truth (control.forced_response, clamped subsystem): {t_ctrl:.3f} s")
    print(
        f"{'':24}{'recursion':>12}{'sampled conv':>14}{'ratio':>8}{'err recursion':>16}{'err sampled':>14}"
    )
    for label, tr, td, yr, yd, ref in (
        ("P_p (eq. 8)", t_rec_p, t_dir_p, Pp, Pp_dir, Pp_true),
        ("P_a (eq. 9)", t_rec_a, t_dir_a, Pa, Pa_dir, Pa_true),
    ):
        print(
            f"{label:24}{tr:11.4f}s{td:13.4f}s{td / tr:8.1f}{rel(yr, ref):16.2e}{rel(yd, ref):14.2e}"
        )
    print("errors: max |y - truth| / max |truth|; ratio = sampled time / recursion time")


if __name__ == "__main__":
    main()
