"""The check of the given masses (a likelihood ratio of a common mass scale).

Masses twice too large or too small are warned on both muscles (the data contradict
them, or, where a first-order hold fits them as well as a held load fits the right ones,
the data are said not to determine them); the right masses and masses 1 % off are not.
Seeds other than those the check was designed on; muscle C was kept out of its design.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from _lab_recordings import MUSCLE_A, MUSCLE_B, MUSCLE_C, lab_recording

from myochain.identification import IdentificationWarning, greybox_identify

MUSCLES = {"A": MUSCLE_A, "B": MUSCLE_B, "C": MUSCLE_C}
MASS_CODES = {"masses_contradicted", "masses_undetermined"}


def _fit(muscle, seed, factor):
    truth = MUSCLES[muscle]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = greybox_identify(lab_recording(truth, seed=seed), factor * truth.m)
    said = [str(w.message) for w in caught if issubclass(w.category, IdentificationWarning)]
    return res, said


@pytest.mark.parametrize(
    ("muscle", "seed", "factor"),
    [("A", 21, 2.0), ("A", 22, 0.5), ("B", 23, 2.0), ("B", 24, 0.5), ("C", 25, 2.0)],
)
def test_wrong_masses_are_warned(muscle, seed, factor):
    res, said = _fit(muscle, seed, factor)
    codes = {p.code for p in res.diagnostics.problems}
    test = res.diagnostics.figures["mass_scale"]
    assert codes & MASS_CODES, (codes, test)
    assert res.verdict != "ok"
    assert sum("masses" in s for s in said) == 1, said  # one line
    if "masses_contradicted" in codes:
        # Reference: the chi-square quantile of one degree of freedom at the level shared
        # by the holds tried (1e-3 / 2: 12.1); the statistic is a lower bound of the
        # likelihood ratio, so a rejection is never an artefact of the approximation.
        assert test["statistic"] > test["critical"] > 12.0
        # the scale found points back to the truth: masses 2x too large, a scale < 1
        assert (test["scale"] < 1.0) == (factor > 1.0), test
    else:
        # the only way the check may not contradict masses 2x wrong on a 1 kHz recording
        # of exact steps: a first-order hold was chosen, with which the given masses fit
        # within the critical value of a held load with masses near the truth; the
        # option that decides is named
        assert test["confounded_with_hold"] and res.choices["hold"]["value"] == "foh"
        held = test["per_hold"]["zoh"]["scale"] * factor
        assert abs(np.log(held)) < np.log(1.3), held
        assert any("--hold" in s for s in said), said


@pytest.mark.parametrize(("muscle", "seed", "factor"), [("A", 26, 1.0), ("B", 27, 1.01)])
def test_right_masses_are_not_warned(muscle, seed, factor):
    res, said = _fit(muscle, seed, factor)
    assert not said, said
    assert res.verdict == "ok"
    test = res.diagnostics.figures["mass_scale"]
    # Reference: the standard error of log s measured on these recordings, about 0.04
    # (masses as given); the right masses sit within 4 standard errors of the scale.
    assert test["se_log_scale"] < 0.06
    assert abs(np.log(test["per_hold"]["zoh"]["scale"] * factor)) < 4 * test["se_log_scale"]
    assert test["statistic"] < test["critical"]
