"""Grey-box output-error fit of K and L to raw markers (acceptance protocol)."""

from __future__ import annotations

import warnings

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from myochain import IdentificationError, Muscle, MuscleParameters, Recording  # noqa: E402
from myochain.identification import (  # noqa: E402
    Estimate,
    IdentificationWarning,
    PiecewiseMuscle,
    greybox_identify,
    simulate_protocol,
    stepwise_protocol,
)

PAPER = MuscleParameters.paper()


@pytest.fixture(scope="module")
def acceptance():
    """6 levels of 5 N up and back down, 1 s per step, 1 kHz, marker noise sd 0.02 mm."""
    pr = stepwise_protocol((5, 10, 15, 20, 25, 30), step_duration=1.0, rate=1000.0)
    return simulate_protocol(Muscle(PAPER), pr, noise_sd=2e-5, rng=20100101)


def z_scores(est, se, truth):
    return np.abs((est - truth) / se)


def test_acceptance_protocol_started_from_the_paper_estimates(acceptance):
    res = greybox_identify(acceptance, PAPER.m)  # start="paper"
    # Reference: the true parameters used to simulate; acceptance 0.5 % (K), 3 % (L).
    np.testing.assert_allclose(res.params.K, PAPER.K, rtol=5e-3)
    np.testing.assert_allclose(res.params.L, PAPER.L, rtol=3e-2)
    z = np.concatenate(
        [z_scores(res.params.K, res.K_se, PAPER.K), z_scores(res.params.L, res.L_se, PAPER.L)]
    )
    assert (z <= 3).sum() >= 9, z
    # Reference: the simulated noise level 2e-5 m; 13001 samples -> sd of its estimate ~0.6 %.
    np.testing.assert_allclose(res.noise_sd, 2e-5, rtol=0.03)
    assert res.residuals.shape == (5, acceptance.t.size)
    assert np.nanstd(res.residuals) == pytest.approx(2e-5, rel=0.03)
    assert res.params.extra == {}
    data = res.to_dict()
    assert set(data) >= {"K", "L", "m", "K_se", "L_se", "per_step", "per_work"}
    np.testing.assert_allclose(MuscleParameters.from_dict(data).K, res.params.K)
    fig = res.plot().figure
    assert fig.axes[-1].get_xlabel() == "Time [s]"
    assert "[mm]" in fig.axes[0].get_ylabel()
    plt.close(fig)


def test_missing_marker_samples_are_skipped(acceptance):
    rng = np.random.default_rng(9)
    cols = dict(acceptance.columns)
    for k in range(5):
        x = cols[f"x{k}"].copy()
        x[rng.random(x.size) < 0.03] = np.nan  # 3 % of the samples missing
        cols[f"x{k}"] = x
    res = greybox_identify(Recording(acceptance.t, cols), PAPER.m, start="quick")
    # Reference: the true parameters; acceptance tolerances.
    np.testing.assert_allclose(res.params.K, PAPER.K, rtol=5e-3)
    np.testing.assert_allclose(res.params.L, PAPER.L, rtol=3e-2)
    assert np.isnan(res.residuals).sum() == sum(np.isnan(cols[f"x{k}"]).sum() for k in range(5))


@pytest.mark.slow
def test_work_dependent_truth_is_recovered_per_work_and_step():
    # Truth: a switched muscle, shortening 20 % stiffer and 20 % less damped.
    Kw, Lw = PAPER.K, PAPER.L
    Ks, Ls = 1.2 * PAPER.K, 0.8 * PAPER.L
    truth = PiecewiseMuscle(
        PAPER.m,
        [Estimate("w", "lengthening", (), (0.0, 1.0), Kw, Lw)],
        [Estimate("s", "shortening", (), (1.0, 0.0), Ks, Ls)],
    )
    pr = stepwise_protocol((5.0, 10.0, 15.0), step_duration=1.0, rate=1000.0)
    sim = truth.simulate(pr.t, {"P_ext": pr.P_ext})
    rng = np.random.default_rng(5)
    cols = {f"x{k}": sim.x[k] + rng.normal(0, 2e-5, pr.t.size) for k in range(5)}
    cols["P_ext"] = pr.P_ext
    # The pooled fit (one K, L for both kinds of work) cannot describe these markers: it
    # says so (residuals ~5x the noise level here), however well the per-work fits do.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = greybox_identify(Recording(pr.t, cols), PAPER.m, start="quick", per=("work", "step"))
    said = [str(w.message) for w in caught if issubclass(w.category, IdentificationWarning)]
    assert any("residuals above the marker noise" in m for m in said), said
    assert any("differ between lengthening and shortening" in m for m in said), said
    assert res.verdict != "ok"
    works = {w.work: w for w in res.works}
    # Reference: the coefficients of the switched muscle that generated the data; 4 SE.
    for work, K, L in (("lengthening", Kw, Lw), ("shortening", Ks, Ls)):
        w = works[work]
        assert np.all(z_scores(w.K, w.K_se, K) < 4), (work, w.K / K - 1)
        assert np.all(z_scores(w.L, w.L_se, L) < 4), (work, w.L / L - 1)
        # the fit is informative: tendon coefficients are the least determined (a few %)
        assert np.all(w.K_se < 0.05 * K) and np.all(w.L_se < 0.1 * L)
    # a step whose window alone does not determine all ten coefficients is left out, and
    # the notes say which; here at most one of the six
    assert len(res.steps) >= 5, res.diagnostics.notes
    assert len(res.steps) == 6 or any("not fitted separately" in n for n in res.diagnostics.notes)
    for s in res.steps:
        K, L = (Kw, Lw) if s.work == "lengthening" else (Ks, Ls)
        assert np.all(z_scores(s.K, s.K_se, K) < 4), (s.label, s.K / K - 1)
        assert np.all(z_scores(s.L, s.L_se, L) < 4), (s.label, s.L / L - 1)
    # The pooled fit mixes both kinds: it cannot match either within its SE everywhere.
    assert np.any(z_scores(res.params.K, res.K_se, Kw) > 10)
    df = res.to_pandas()
    assert df["label"].tolist()[:3] == ["all", "lengthening", "shortening"]


def test_bad_arguments(acceptance):
    with pytest.raises(IdentificationError, match="masses m0..m4"):
        greybox_identify(acceptance)
    with pytest.raises(ValueError, match="per must be one of"):
        greybox_identify(acceptance, PAPER.m, per=("range",))
    with pytest.raises(ValueError, match="start must be one of"):
        greybox_identify(acceptance, PAPER.m, start="best")
    with pytest.raises(TypeError, match="start must be MuscleParameters"):
        greybox_identify(acceptance, PAPER.m, start=[1.0] * 5)
    with pytest.raises(ValueError, match="noise_model must be one of"):
        greybox_identify(acceptance, PAPER.m, noise_model="white")


def test_noise_free_markers_are_fitted_exactly():
    pr = stepwise_protocol((5.0, 10.0), step_duration=1.0, rate=1000.0)
    rec = simulate_protocol(Muscle(PAPER), pr, noise_sd=0.0)
    res = greybox_identify(rec, PAPER.m, start="quick")
    # Reference: the true parameters that generated the noise-free data.
    np.testing.assert_allclose(res.params.K, PAPER.K, rtol=1e-6)
    np.testing.assert_allclose(res.params.L, PAPER.L, rtol=1e-6)
    assert np.all(res.noise_sd < 1e-9)
