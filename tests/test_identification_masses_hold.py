"""The mass check where the masses are confounded with the hold, and on a muscle kept aside.

On a 1 kHz recording of exact load steps a first-order hold advances each step by half a
sample, much as lighter masses would: on muscle B masses twice too large with a
first-order hold fit about as well as the right ones with a held load (likelihood ratios
of 4 to 23 between them on the seeds of the design). There the check must say the masses
are not determined, and giving the hold must make it decisive.
"""

from __future__ import annotations

from _mass_checks import check_warned, fit_masses


def test_masses_confounded_with_the_hold_are_said_to_be_undetermined():
    # seed 3, one of the design's, is such a case (likelihood ratio 3.8 for the held load)
    res, said = fit_masses("B", 3, 2.0)
    check_warned(res, said, 2.0)
    assert {p.code for p in res.diagnostics.problems} >= {"masses_undetermined"}
    # the hold given, the same recording contradicts the masses
    res, said = fit_masses("B", 3, 2.0, hold="zoh")
    test = res.diagnostics.figures["mass_scale"]
    assert "masses_contradicted" in {p.code for p in res.diagnostics.problems}, test
    # Reference: chi-square quantile of 1 degree of freedom at 1e-3 (10.8, one hold tried);
    # measured 590-630 for B's 2x with the held load on the design's seeds
    assert test["statistic"] > 100 > test["critical"] > 10.0


def test_masses_of_a_muscle_kept_aside():
    res, said = fit_masses("C", 25, 2.0)
    check_warned(res, said, 2.0)
