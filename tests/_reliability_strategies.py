"""Hypothesis strategies shared by the reliability suites (random valid muscles, inputs)."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from myochain import Muscle, MuscleParameters

#: log10 ranges of the coefficients: each spans three decades around the paper's values.
K_RANGE = (2.5, 5.5)  # N/m
L_RANGE = (0.0, 3.5)  # N s/m
M_RANGE = (-5.0, -1.0)  # kg


def log_uniform(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False).map(lambda e: 10.0**e)


def coefficients(rng: tuple[float, float]) -> st.SearchStrategy[list[float]]:
    return st.lists(log_uniform(*rng), min_size=5, max_size=5)


@st.composite
def muscle_parameters(draw: st.DrawFn) -> MuscleParameters:
    """Random valid coefficients, each log-uniform over three decades."""
    return MuscleParameters(
        K=draw(coefficients(K_RANGE)), L=draw(coefficients(L_RANGE)), m=draw(coefficients(M_RANGE))
    )


muscles = muscle_parameters().map(Muscle)
seeds = st.integers(0, 2**32 - 1)


def random_inputs(seed: int, n: int, names=("P_ext", "P11", "P12", "P21", "P22", "P31", "P32")):
    """Seeded random-walk inputs (N), a few of them set, smooth enough for the first-order hold."""
    rng = np.random.default_rng(seed)
    chosen = [nm for nm in names if rng.random() < 0.7] or [names[0]]
    return {nm: 10.0 * np.cumsum(rng.standard_normal(n)) / np.sqrt(n) for nm in chosen}
