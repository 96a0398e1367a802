"""The work- and length-dependent switched muscle, checked against Radau and closed forms."""

from __future__ import annotations

import json

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from myochain import (  # noqa: E402
    IdentificationError,
    Muscle,
    MuscleParameters,
    ParameterError,
    SignalNameError,
    simulate,
)
from myochain.identification import (  # noqa: E402
    Estimate,
    PiecewiseMuscle,
    paper_identify,
    simulate_protocol,
    stepwise_protocol,
)

PAPER = MuscleParameters.paper()
K, L = PAPER.K, PAPER.L


def row(work, lo, hi, fk, fl):
    return Estimate(work, work, (), (lo, hi), fk * K, fl * L)


def markers(sim) -> np.ndarray:
    return np.vstack([sim[f"x{k}"] for k in range(5)])


def test_one_coefficient_set_is_eq6():
    pr = stepwise_protocol((5.0, 10.0), step_duration=0.5, rate=1000.0)
    pw = PiecewiseMuscle.from_parameters(PAPER)
    res = pw.simulate(pr.t, {"P_ext": pr.P_ext})
    # Reference: the exact simulation of eq. 6 (myochain.simulate, 10 states, ZOH).
    ref = simulate(Muscle(PAPER), pr.t, {"P_ext": pr.P_ext}, initial_state="static")
    scale = np.abs(res.x).max()
    assert np.abs(res.x - markers(ref)).max() / scale < 1e-8
    v_ref = np.vstack([ref[f"v{k}"] for k in range(5)])
    assert np.abs(res.v - v_ref).max() / np.abs(v_ref).max() < 1e-8
    # Reference: with one set the spring forces are K_k e_k (e_k = x_{k+1} - x_k, e_4 = -x_4).
    e = np.vstack([res.x[1:] - res.x[:-1], -res.x[-1:]])
    spring = K[:, None] * e
    assert np.abs(res.s - spring).max() / np.abs(spring).max() < 1e-8


def test_switched_muscle_matches_radau():
    lengthening = [
        row("lengthening", 0.0, 0.006, 1.0, 1.0),
        row("lengthening", 0.006, 0.02, 1.3, 0.8),
    ]
    shortening = [row("shortening", 0.02, 0.006, 1.1, 1.2), row("shortening", 0.006, 0.0, 0.9, 1.1)]
    pw = PiecewiseMuscle(PAPER.m, lengthening, shortening)
    pr = stepwise_protocol((5.0, 10.0), step_duration=0.4, rate=1000.0)
    exact = pw.simulate(pr.t, {"P_ext": pr.P_ext})
    radau = pw.simulate(pr.t, {"P_ext": pr.P_ext}, method="radau", rtol=1e-9)
    # Reference: scipy's implicit Radau IIA with event location on the same switched ODE.
    for name in ("x", "v", "s"):
        a, b = getattr(exact, name), getattr(radau, name)
        assert np.abs(a - b).max() / np.abs(b).max() < 1e-6, name
    assert len(exact.events) == len(radau.events) >= 6
    for (ta, da), (tb, db) in zip(exact.events, radau.events, strict=True):
        assert da == db
        assert ta == pytest.approx(tb, abs=1e-9)
    kinds = {d for _, d in exact.events}
    assert "part 0 -> shortening" in kinds and "lengthening range -> 1" in kinds
    np.testing.assert_array_equal(exact.work, radau.work)


def test_shortening_after_lengthening_follows_the_incremental_closed_form():
    fw, fs = 1.0, 1.25  # shortening 25 % stiffer
    pw = PiecewiseMuscle(
        PAPER.m, [row("lengthening", 0.0, 1.0, fw, 1.0)], [row("shortening", 1.0, 0.0, fs, 0.7)]
    )
    pr = stepwise_protocol((10.0,), step_duration=2.0, rate=500.0)  # 0 -> 10 -> 0 N
    res = pw.simulate(pr.t, {"P_ext": pr.P_ext})

    # Reference: tangent springs: stretch e = 10/K_w after loading, 10/K_w - 10/K_s after
    # unloading (a hysteresis loop); e_k = x_{k+1} - x_k, e_4 = -x_4.
    def stretch(x):
        return np.append(x[1:] - x[:-1], 0.0) - np.append(np.zeros(4), x[-1])

    loaded, unloaded = res.x[:, 2 * 1000 - 1], res.x[:, -1]
    np.testing.assert_allclose(stretch(loaded), 10.0 / (fw * K), rtol=1e-7)
    np.testing.assert_allclose(stretch(unloaded), 10.0 / (fw * K) - 10.0 / (fs * K), rtol=1e-6)
    assert np.all(res.work[:, -1] == 1) and np.all(res.work[:, 1000] == 0)
    df = res.to_pandas()
    assert {"t", "x0", "v4", "s2", "work3"} <= set(df.columns)
    # named access by the closed form: loaded, x3 = -(e3 + e4) = -10/fw (1/K3 + 1/K4)
    np.testing.assert_allclose(
        res["x3"][2 * 1000 - 1], -10.0 / fw * (1.0 / K[3] + 1.0 / K[4]), rtol=1e-7
    )
    fig = res.plot().figure
    assert fig.axes[0].get_ylabel() == "Displacement [mm]"
    plt.close(fig)
    with pytest.raises(SignalNameError, match="x0..x4"):
        res["F_ins"]


def test_built_from_a_paper_table_and_its_json(tmp_path):
    pr = stepwise_protocol((5.0, 10.0), step_duration=2.0, rate=1000.0)
    rec = simulate_protocol(Muscle(PAPER), pr, noise_sd=0.0, derivatives=True)
    result = paper_identify(rec, PAPER.m)
    path = tmp_path / "p.json"
    path.write_text(json.dumps(result.to_dict()))
    loaded = MuscleParameters.load(path)
    ref = simulate(Muscle(PAPER), pr.t, {"P_ext": pr.P_ext}, initial_state="static")
    for pw in (PiecewiseMuscle.from_result(result), PiecewiseMuscle.from_parameters(loaded)):
        assert len(pw.tables[0]) == 2 and len(pw.tables[1]) == 2
        res = pw.simulate(pr.t, {"P_ext": pr.P_ext})
        # Reference: eq. 6 with the true parameters (every row recovers them to 1e-6).
        assert np.abs(res.x - markers(ref)).max() / np.abs(res.x).max() < 1e-5


def test_bad_tables():
    with pytest.raises(IdentificationError, match="at least one row"):
        PiecewiseMuscle(PAPER.m, [], [])
    bad = Estimate("w", "lengthening", (), (0.0, 1.0), -K, L)
    with pytest.raises(ParameterError, match=r"K\[0\]"):
        PiecewiseMuscle(PAPER.m, [bad], [])
    with pytest.raises(ParameterError, match="rate_band"):
        PiecewiseMuscle(PAPER.m, [row("lengthening", 0, 1, 1, 1)], [], rate_band=0.0)
    pw = PiecewiseMuscle(PAPER.m, [row("lengthening", 0, 1, 1, 1)], [])
    with pytest.raises(ValueError, match="initial_work"):
        pw.simulate(np.arange(10) * 1e-3, initial_work="resting")
