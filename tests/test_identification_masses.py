"""The check of the given masses (a likelihood ratio of a common mass scale).

Masses twice too large or too small are warned on both muscles (the data contradict
them, or, where a first-order hold fits them as well as a held load fits the right ones,
the data are said not to determine them); the right masses and masses 1 % off are not.
Seeds other than those the check was designed on (1-3); muscle C, kept out of its design,
and the case where the masses are confounded with the hold are in
``test_identification_masses_hold.py``.
"""

from __future__ import annotations

import numpy as np
import pytest
from _mass_checks import SHORT, check_warned, fit_masses


@pytest.mark.parametrize(
    ("muscle", "seed", "factor", "levels"),
    [
        ("A", 21, 2.0, None),
        ("A", 22, 0.5, SHORT),  # likelihood ratios of 0.5x: 120-230 on the long protocol
        ("B", 23, 2.0, None),
        ("B", 24, 0.5, SHORT),
    ],
)
def test_wrong_masses_are_warned(muscle, seed, factor, levels):
    res, said = fit_masses(muscle, seed, factor, *(() if levels is None else (levels,)))
    check_warned(res, said, factor)


@pytest.mark.parametrize(("muscle", "seed", "factor"), [("A", 26, 1.0), ("B", 27, 1.01)])
def test_right_masses_are_not_warned(muscle, seed, factor):
    res, said = fit_masses(muscle, seed, factor, SHORT)
    assert not said, said
    assert res.verdict == "ok"
    test = res.diagnostics.figures["mass_scale"]
    # Reference: the standard error of log s measured on the long protocol, about 0.04
    # (masses as given), times sqrt(2) for half as many steps; the right masses sit within
    # 4 standard errors of the scale.
    assert test["se_log_scale"] < 0.08
    assert abs(np.log(test["per_hold"]["zoh"]["scale"] * factor)) < 4 * test["se_log_scale"]
    assert test["statistic"] < test["critical"]
