"""The paper's method: eq. 3 for K at steady states, eq. 4 for L at t_m, per step."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from myochain import IdentificationError, Muscle, MuscleParameters, Recording  # noqa: E402
from myochain.identification import (  # noqa: E402
    IdentificationWarning,
    eq3_stiffness,
    eq4_damping,
    paper_identify,
    simulate_protocol,
    stepwise_protocol,
)

PAPER = MuscleParameters.paper()


@pytest.fixture(scope="module")
def settled():
    """Noise-free protocol with 2 s steps (20 time constants: transient ~2e-9 of the
    step, below the 1e-7 of the acceptance) and exact derivative columns."""
    pr = stepwise_protocol(step_duration=2.0, rate=1000.0)
    return pr, simulate_protocol(Muscle(PAPER), pr, noise_sd=0.0, derivatives=True)


def test_eq3_on_closed_form_static_displacements():
    load = 12.5
    # Reference: closed form x_k = -P sum_{j >= k} 1/K_j for the paper's K.
    x = -load * np.cumsum((1.0 / PAPER.K)[::-1])[::-1]
    np.testing.assert_allclose(eq3_stiffness(load, x), PAPER.K, rtol=1e-12)


def test_eq4_recovers_the_damping_that_built_the_accelerations():
    mu = Muscle(PAPER)
    rng = np.random.default_rng(4)
    x, v = rng.normal(0, 1e-3, 5), rng.normal(0, 1e-2, 5)
    load = 7.0
    # Reference: accelerations from eq. 6 with the true K and L.
    a = (mu.force_matrix[:, 0] * load - mu.stiffness_matrix @ x - mu.damping_matrix @ v) / PAPER.m
    L, canc = eq4_damping(load, x, v, a, PAPER.K, PAPER.m)
    np.testing.assert_allclose(L, PAPER.L, rtol=1e-9)
    assert np.all(canc >= 1.0)


@pytest.mark.parametrize("form", ["secant", "incremental"])
def test_exact_on_settled_noise_free_data(settled, form):
    _, rec = settled
    res = paper_identify(rec, PAPER.m, stiffness=form)
    assert res.kinematics_source.startswith("recording columns")
    assert len(res.steps) == 12
    # Reference: the true parameters that generated the data; acceptance tolerance 1e-6.
    for row in res.steps:
        assert row.valid, row.note
        np.testing.assert_allclose(row.K, PAPER.K, rtol=1e-6, err_msg=row.label)
        np.testing.assert_allclose(row.L, PAPER.L, rtol=1e-6, err_msg=row.label)
    np.testing.assert_allclose(res.params.K, PAPER.K, rtol=1e-6)
    np.testing.assert_allclose(res.params.L, PAPER.L, rtol=1e-6)
    works = {w.work: w for w in res.works}
    assert set(works) == {"lengthening", "shortening"}
    assert works["lengthening"].steps == (1, 2, 3, 4, 5, 6)
    for w in works.values():
        np.testing.assert_allclose(w.K, PAPER.K, rtol=1e-6)
        np.testing.assert_allclose(w.L, PAPER.L, rtol=1e-6)
    last = res.steps[-1]
    if form == "secant":
        assert "zero end load" in last.note and last.info["stiffness_form"] == "incremental"
    # length ranges: elongation -x0 from the closed-form static state
    compliance = np.sum(1.0 / PAPER.K)
    assert res.steps[0].elongation[0] == pytest.approx(0.0, abs=1e-12)
    assert res.steps[0].elongation[1] == pytest.approx(5.0 * compliance, rel=1e-7)
    assert res.steps[6].elongation == pytest.approx((30 * compliance, 25 * compliance), rel=1e-7)


def test_table_json_and_plot(settled):
    _, rec = settled
    res = paper_identify(rec, PAPER)
    df = res.to_pandas()
    assert {"work", "elongation_begin", "K0", "L4", "t_m", "eq4_cancellation"} <= set(df.columns)
    data = res.to_dict()
    back = MuscleParameters.from_dict(data)
    np.testing.assert_allclose(back.K, PAPER.K, rtol=1e-6)
    assert len(data["per_step"]) == 12 and len(data["per_work"]) == 2
    fig = res.plot(truth=PAPER).figure
    assert fig.axes[0].get_ylabel() == "K [N/m]"
    plt.close(fig)


def test_given_t_m_delay_is_used(settled):
    pr, rec = settled
    res = paper_identify(rec, PAPER.m, t_m=0.05)
    for row, t0 in zip(res.steps, pr.step_times, strict=True):
        assert row.info["t_m"] == pytest.approx(t0 + 0.05, abs=1e-9)
        np.testing.assert_allclose(row.L, PAPER.L, rtol=1e-6)


def test_t_m_outside_its_step_is_an_error(settled):
    pr, rec = settled
    times = list(pr.step_times + 0.01)
    times[3] = 0.5  # before step 4
    with pytest.raises(IdentificationError, match="step 4: t_m"):
        paper_identify(rec, PAPER.m, t_m=times)


def test_zero_denominator_in_eq4_names_the_step(settled):
    pr, rec = settled
    times = list(pr.step_times + 0.01)
    times[1] = pr.step_times[1] + 1.99  # end of step 2: velocities ~e^-20 of the step's
    with pytest.warns(IdentificationWarning, match=r"step 2 .*zero denominator in eq. 4"):
        res = paper_identify(rec, PAPER.m, t_m=times)
    assert not res.steps[1].valid and "equal velocities" in res.steps[1].note
    assert all(r.valid for i, r in enumerate(res.steps) if i != 1)
    np.testing.assert_allclose(res.params.L, PAPER.L, rtol=1e-6)


def test_zero_denominator_in_eq3_names_the_step(settled):
    pr, rec = settled
    cols = dict(rec.columns)
    x1 = cols["x1"].copy()
    window = slice(3 * 2000 + 1600, 4 * 2000)  # steady window of step 3
    x1[window] = cols["x2"][window]  # equal displacements x1 = x2
    cols["x1"] = x1
    with pytest.warns(IdentificationWarning, match=r"step 3 .*zero denominator in eq. 3 for K1"):
        res = paper_identify(Recording(rec.t, cols), PAPER.m)
    assert not res.steps[2].valid
    assert sum(r.valid for r in res.steps) == 11


def test_unsettled_steps_are_reported_and_left_out():
    pr = stepwise_protocol((5.0, 10.0), step_duration=0.15, rate=1000.0)
    rec = simulate_protocol(Muscle(PAPER), pr, noise_sd=0.0, derivatives=True)
    with (
        pytest.warns(IdentificationWarning) as caught,
        pytest.raises(IdentificationError, match="no valid steps"),
    ):
        paper_identify(rec, PAPER.m)
    messages = [str(w.message) for w in caught]
    assert len(messages) == 4
    for number, message in enumerate(messages, start=1):
        assert message.startswith(f"step {number} ") and "not settled" in message


def test_masses_are_required(settled):
    _, rec = settled
    with pytest.raises(IdentificationError, match="masses m0..m4 .* are required"):
        paper_identify(rec, None)
    with pytest.raises(IdentificationError, match="5 finite positive"):
        paper_identify(rec, [1.0, 2.0])
    with pytest.raises(ValueError, match="stiffness"):
        paper_identify(rec, PAPER.m, stiffness="tangent")


def test_invalid_rows_are_strict_json(settled):
    import json

    pr, rec = settled
    times = list(pr.step_times + 0.01)
    times[1] = pr.step_times[1] + 1.99
    with pytest.warns(IdentificationWarning, match="step 2"):
        res = paper_identify(rec, PAPER.m, t_m=times)
    text = json.dumps(res.to_dict(), allow_nan=False)  # raises on NaN
    row = json.loads(text)["per_step"][1]
    assert row["valid"] is False and row["L"] == [None] * 5


def test_eq4_on_smoothed_markers_says_it_is_biased(settled):
    # Noisy markers, derivatives smoothed by the package: eq. 4's L is biased (the
    # regressors' errors), and the method has no standard errors, so it says so once and
    # names the grey-box fit. Measured on this record (the one `myochain simulate
    # --preset stepwise --noise-sd 2e-5 --seed 1` writes, which the message quotes): L0
    # -41.5 %, L4 +63.9 %; asserted: some part beyond 20 %, which is what the warning is
    # for. Exact derivative columns: no such line.
    pr = stepwise_protocol(rate=1000.0)
    rec = simulate_protocol(Muscle(PAPER), pr, noise_sd=2e-5, rng=np.random.default_rng(1))
    with pytest.warns(IdentificationWarning) as caught:
        res = paper_identify(rec, PAPER.m)
    lines = [str(w.message) for w in caught if "eq. 4 rests on" in str(w.message)]
    assert len(lines) == 1 and "greybox_identify" in lines[0]
    assert np.max(np.abs(np.asarray(res.params.L) / PAPER.L - 1)) > 0.2
    _, exact = settled
    import warnings

    with warnings.catch_warnings(record=True) as clean:
        warnings.simplefilter("always")
        paper_identify(exact, PAPER.m)
    assert not any("eq. 4 rests on" in str(w.message) for w in clean)
