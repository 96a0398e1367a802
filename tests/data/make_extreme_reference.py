"""Write ``extreme_reference.json``: 60-digit responses of extreme muscles (test reference).

The numerical-edge-case tests (``tests/test_reliability_numerics.py``) compare myochain's
simulation of very stiff, very soft and nearly massless muscles with this file. Every
value is computed here in 60-digit arithmetic (mpmath), from the matrix exponential of the
augmented system, so it is independent of myochain's discretisation and of double
rounding:

* ``step``: response from rest to the constant input ``U_STEP``,
  ``x(t) = A^-1 (expm(A t) - I) B u``;
* ``ramp``: response from rest to the ramp ``u0 + u1 t``, from ``expm`` of the system
  augmented with ``[t, 1]``;
* ``dt``: the step response of the paper's muscle at ``t = k dt`` for extreme ``dt``.

Run ``python tests/data/make_extreme_reference.py`` (needs ``pip install mpmath``; about
two minutes). The muscles and inputs are those of the test module.
"""

from __future__ import annotations

import json
import os
import sys

import mpmath as mp
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

from test_reliability_numerics import (  # noqa: E402
    DT_CASES,
    EXTREMES,
    PAPER,
    RAMP_TIMES,
    RAMP_U0,
    RAMP_U1,
    STEP_TIMES,
    U_STEP,
)

from myochain import Muscle  # noqa: E402

mp.mp.dps = 60


def _step(muscle: Muscle, times: np.ndarray, u: np.ndarray) -> list[list[float]]:
    A = mp.matrix(muscle.A.tolist())
    b = mp.matrix((muscle.B @ u).tolist())
    Ainv_b = mp.lu_solve(A, b)
    out = []
    for tk in times:
        E = mp.expm(A * mp.mpf(float(tk)))
        out.append([float(v) for v in E * Ainv_b - Ainv_b])
    return np.array(out).T.tolist()


def _ramp(muscle: Muscle, times: np.ndarray, u0: np.ndarray, u1: np.ndarray) -> list:
    n = muscle.A.shape[0]
    M = mp.zeros(n + 2, n + 2)
    for i in range(n):
        for j in range(n):
            M[i, j] = muscle.A[i, j]
    b1, b0 = muscle.B @ u1, muscle.B @ u0
    for i in range(n):
        M[i, n] = b1[i]
        M[i, n + 1] = b0[i]
    M[n, n + 1] = 1
    out = []
    for tk in times:
        E = mp.expm(M * mp.mpf(float(tk)))
        out.append([float(E[i, n + 1]) for i in range(n)])
    return np.array(out).T.tolist()


def main() -> None:
    data: dict[str, dict] = {"step": {}, "ramp": {}, "dt": {}}
    for case, params in EXTREMES.items():
        muscle = Muscle(params)
        data["step"][case] = _step(muscle, STEP_TIMES, U_STEP)
    for case, params in {"paper": PAPER, **EXTREMES}.items():
        data["ramp"][case] = _ramp(Muscle(params), RAMP_TIMES, RAMP_U0, RAMP_U1)
    for dt in DT_CASES:
        data["dt"][repr(dt)] = _step(Muscle(PAPER), np.arange(6) * dt, U_STEP)
    path = os.path.join(HERE, "extreme_reference.json")
    with open(path, "w", encoding="utf-8") as fh:
        json.dump({"digits": mp.mp.dps, **data}, fh, indent=1)
        fh.write("\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
