"""Grey-box identification on recordings with a laboratory's imperfections.

Two muscles of our own (``tests/_lab_recordings.py``), the imperfections one at a time,
several seeds. Each case either meets the acceptance limits (worst K within 1 %, worst L
within 5 % of the truth) with no warning, or, where the data cannot determine the
numbers, warns and says so in the verdict. The fast tests take one muscle and seed per
case; the slow ones run every case on both muscles and calibrate the standard errors.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from _lab_recordings import CASES, MUSCLE_A, MUSCLE_B, lab_recording

from myochain.identification import IdentificationWarning, greybox_identify

MUSCLES = {"A": MUSCLE_A, "B": MUSCLE_B}
#: Acceptance limits: worst relative error of K and of L.
K_LIMIT, L_LIMIT = 0.01, 0.05


def _fit(truth, rec, masses=None):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = greybox_identify(rec, truth.m if masses is None else masses)
    said = [str(w.message) for w in caught if issubclass(w.category, IdentificationWarning)]
    eK = float(np.max(np.abs(res.params.K / truth.K - 1)))
    eL = float(np.max(np.abs(res.params.L / truth.L - 1)))
    return res, said, eK, eL


def _check(case, res, said, eK, eL):
    # Reference: the true parameters of the simulation; the acceptance limits. A case
    # outside them must have warned and said so in its verdict.
    if eK > K_LIMIT or eL > L_LIMIT:
        assert said and res.verdict != "ok", (case, eK, eL, res.verdict)
    if case == "clean":
        assert not said, said  # no false alarm on a clean recording
        assert res.verdict == "ok"


FAST = [
    ("clean", "A", 1),
    ("starts loaded", "B", 2),
    ("drift 0.005 mm/s", "A", 3),
    ("foh 250 Hz", "B", 4),
]


@pytest.mark.parametrize(("case", "muscle", "seed"), FAST)
def test_lab_case(case, muscle, seed):
    truth = MUSCLES[muscle]
    res, said, eK, eL = _fit(truth, lab_recording(truth, seed=seed, **CASES[case]))
    _check(case, res, said, eK, eL)
    # these cases are determined by the data: within the limits, whatever was said
    assert eK <= K_LIMIT and eL <= L_LIMIT, (eK, eL)


@pytest.mark.parametrize(("muscle", "seed"), [("A", 5)])
def test_masses_given_twice_too_large(muscle, seed):
    # Masses twice too large either leave K and L within the limits (the masses of these
    # muscles matter little against their damping), or the data contradict them and the
    # fit says so; the mass test itself is reported in the diagnostics either way.
    truth = MUSCLES[muscle]
    res, said, eK, eL = _fit(truth, lab_recording(truth, seed=seed), masses=2 * truth.m)
    mass = res.diagnostics.figures["mass_scale"]
    assert 0.0 <= mass["p_value"] <= 1.0 and mass["scale"] > 0
    if eK > K_LIMIT or eL > L_LIMIT:
        assert "masses_contradicted" in [p.code for p in res.diagnostics.problems], said
        assert res.verdict != "ok"


@pytest.mark.slow
@pytest.mark.parametrize("muscle", ["A", "B"])
@pytest.mark.parametrize("case", list(CASES))
def test_lab_battery(case, muscle):
    truth = MUSCLES[muscle]
    seed = 0
    res, said, eK, eL = _fit(truth, lab_recording(truth, seed=seed, **CASES[case]))
    _check(case, res, said, eK, eL)


@pytest.mark.slow
def test_standard_errors_are_calibrated():
    # Reference: for a calibrated standard error, |error| <= 2 SE holds for 95 % of the
    # coefficients; the acceptance asks >= 90 % over >= 20 seeds (10 per muscle, 200
    # coefficients: a calibrated fit falls below 90 % with probability ~0.3 %).
    inside = total = 0
    for truth in (MUSCLE_A, MUSCLE_B):
        for seed in range(200, 210):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", IdentificationWarning)
                res = greybox_identify(lab_recording(truth, seed=seed), truth.m)
            z = np.concatenate(
                [(res.params.K - truth.K) / res.K_se, (res.params.L - truth.L) / res.L_se]
            )
            inside += int(np.sum(np.abs(z) <= 2))
            total += z.size
    assert inside >= 0.9 * total, inside / total
