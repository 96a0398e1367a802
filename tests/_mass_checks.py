"""Shared by the tests of the mass check: a fit with given masses, and what it must say."""

from __future__ import annotations

import warnings

import numpy as np
from _lab_recordings import MUSCLE_A, MUSCLE_B, MUSCLE_C, lab_recording

from myochain.identification import IdentificationWarning, greybox_identify

__all__ = ["MUSCLES", "MASS_CODES", "SHORT", "fit_masses", "check_warned"]

MUSCLES = {"A": MUSCLE_A, "B": MUSCLE_B, "C": MUSCLE_C}
MASS_CODES = {"masses_contradicted", "masses_undetermined"}
#: Loads of a shorter protocol (6 steps instead of 12), for the cases far from the limits.
SHORT = (5.0, 12.0, 20.0)


def fit_masses(muscle, seed, factor, levels=(5.0, 10.0, 15.0, 20.0, 25.0, 30.0), **options):
    """Fit a recording of ``muscle`` with its masses times ``factor``: result, warnings."""
    truth = MUSCLES[muscle]
    rec = lab_recording(truth, seed=seed, levels=levels)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = greybox_identify(rec, factor * truth.m, **options)
    said = [str(w.message) for w in caught if issubclass(w.category, IdentificationWarning)]
    return res, said


def check_warned(res, said, factor):
    """The assertions on a fit with masses ``factor`` times the truth (factor 2 or 0.5)."""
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
        # within the critical value of a held load with masses near the truth (within
        # 30 %: 7 standard errors of log s, about 0.04); the option that decides is named
        assert test["confounded_with_hold"] and res.choices["hold"]["value"] == "foh"
        held = test["per_hold"]["zoh"]["scale"] * factor
        assert abs(np.log(held)) < np.log(1.3), held
        assert any("hold='zoh'" in s for s in said), said
