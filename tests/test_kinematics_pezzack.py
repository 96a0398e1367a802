"""Acceleration from Pezzack's noisy angle data (tests/data/pezzack.txt, CC-BY-4.0)."""

from __future__ import annotations

import os

import numpy as np
import pytest

from myochain.kinematics import estimate_kinematics

DATA = os.path.join(os.path.dirname(__file__), "data", "pezzack.txt")


@pytest.fixture(scope="module")
def pezzack() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    d = np.loadtxt(DATA, skiprows=6)
    return d[:, 0], d[:, 2], d[:, 3]


def _pct_rmse(a: np.ndarray, ref: np.ndarray) -> float:
    # Samples 2..end: the first two accelerometer values are not measured.
    return 100 * np.sqrt(np.mean((a[2:] - ref[2:]) ** 2)) / np.sqrt(np.mean(ref[2:] ** 2))


def test_automatic_model_choice_beats_published_figures(pezzack) -> None:  # noqa: ANN001
    t, z, acc = pezzack
    res = estimate_kinematics(t, z, model="auto")
    # Reference: the accelerometer record (Pezzack, Norman & Winter 1977). Acceptance
    # 18 % RMSE relative to its RMS; the best published figure is 18.7 % (Whittaker,
    # GCV). Model weights and both noise levels come from the likelihood of the
    # innovations; nothing is set for this file. (About 16.9 %.)
    assert _pct_rmse(res.acceleration[0], acc) <= 18.0
    # The average is over the three models with their posterior probabilities: for any
    # record, each weight is exp(l_m - max l) normalised (closed form from the reported
    # log-likelihoods; rounding tolerance), and the most likely model weighs most.
    lik, w = res.model_log_likelihood, res.model_weights
    assert res.model == "auto" and res.best_model == max(lik, key=lik.__getitem__)
    assert set(w) == {"white-jerk", "constant-acceleration", "white-snap"}
    top = max(lik.values())
    norm = sum(np.exp(v - top) for v in lik.values())
    for m, v in lik.items():
        assert w[m] == pytest.approx(np.exp(v - top) / norm, rel=1e-9, abs=1e-300)
    assert w[res.best_model] == max(w.values())
    # The estimated noise sd is that of the added noise: Noisy - Raw has sd 0.0063 rad
    # (computed from the file's own columns); 10 % tolerance.
    d = np.loadtxt(DATA, skiprows=6)
    np.testing.assert_allclose(res.noise_sd[0], np.std(d[:, 2] - d[:, 1]), rtol=0.10)


def test_selection_beats_published_figures_and_loses_nothing(pezzack) -> None:  # noqa: ANN001
    t, z, acc = pezzack
    res = estimate_kinematics(t, z)
    # Acceptance: the default (model="select") at most 17 % and within 1 point of the
    # best stationary model on this smooth record (measured 16.76 %, the adaptive model;
    # best stationary, constant acceleration, 16.76 %; "auto" 16.87 %). Nothing is set
    # for this file.
    pct = _pct_rmse(res.acceleration[0], acc)
    assert res.model == "select" and pct <= 17.0
    stationary = ("white-jerk", "constant-acceleration", "white-snap", "auto")
    best = min(
        _pct_rmse(estimate_kinematics(t, z, model=m).acceleration[0], acc) for m in stationary
    )
    assert pct <= best + 1.0


def test_white_jerk_reproduces_the_published_rts_figure(pezzack) -> None:  # noqa: ANN001
    t, z, acc = pezzack
    res = estimate_kinematics(t, z, model="white-jerk")
    # Reference: the published RTS white-jerk ML figure, 21.5 % (shared benchmark table);
    # ours must be no worse (it is about 19.6 %) and clearly better than the raw second
    # difference of the noisy data.
    pct = _pct_rmse(res.acceleration[0], acc)
    assert pct <= 21.5
    dt = t[1] - t[0]
    raw = np.gradient(np.gradient(z, dt), dt)
    assert pct < 0.5 * _pct_rmse(raw, acc)
