"""The admissible-state check: violations with their signal and time span."""

import numpy as np
import pytest

from myochain import ParameterError, SignalNameError, check_admissible, figure_c


def test_spans_on_a_constructed_signal():
    t = np.arange(10) * 0.1
    y = np.array([1, 1, -1, -2, 1, 1, 5, 5, 1, 1], dtype=float)
    rec = {"t": t, "F_ins": y}
    rep = check_admissible(rec, {"F_ins": (0.0, 4.0)})
    spans = [(v.signal, v.t_start, v.t_end, v.extreme) for v in rep.violations]
    assert spans == [
        ("F_ins", 0.2, 0.30000000000000004, -2.0),
        ("F_ins", 0.6000000000000001, 0.7000000000000001, 5.0),
    ]
    assert not rep.admissible
    assert len(rep.to_pandas()) == 2


def test_default_bounds_on_figure_c():
    # Tendons carry tension only by default. In figure C the origin junction force goes
    # negative after P_ext is released at 0.25 s and dips to about -8 N when the
    # contraction ends at 0.4 s (read off the plotted F_or): a real violation.
    r = figure_c(dt=1e-4)
    rep = check_admissible(r)
    assert set(rep.bounds) == {"F_ins", "F_or", "P_ten_or"}
    late = [v for v in rep.violations if v.signal == "F_or" and v.t_start > 0.25]
    assert late and late[0].extreme < -1.0
    # With generous bounds everything is admissible.
    ok = check_admissible(r, {"F_or": (-100.0, 100.0)})
    assert ok.admissible and bool(ok)


def test_bad_bounds():
    r = {"t": np.arange(3.0), "F_ins": np.zeros(3)}
    with pytest.raises(ParameterError, match="lower <= upper"):
        check_admissible(r, {"F_ins": (1.0, 0.0)})
    with pytest.raises(SignalNameError, match="x9"):
        check_admissible(figure_c(dt=1e-3, t_end=0.01), {"x9": (0.0, 1.0)})
