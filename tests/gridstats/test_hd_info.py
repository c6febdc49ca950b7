import numpy as np
import pytest
from scipy.special import i0, i1

import gridstats as gs


def test_von_mises_tuning_recovers_i1_over_i0(rng):
    th = rng.uniform(0, 2 * np.pi, 400_000)
    kappa = np.array([0.5, 1.0, 2.0, 4.0, 8.0])
    mu = np.array([0.3, 1.0, 2.0, 4.0, 5.5])
    h = gs.hd_scores(th, np.exp(kappa * np.cos(th[:, None] - mu)))
    # Random headings: the sampling error is ~3e-5 here; the docs promise ~1e-4.
    np.testing.assert_allclose(h["mvl"], i1(kappa) / i0(kappa), atol=1e-4, rtol=0)
    err = (h["preferred"] - np.degrees(mu) + 180) % 360 - 180
    assert np.abs(err).max() < 1.0
    # Evenly covered headings: the binning correction is exact for the first Fourier coefficient.
    even = (np.arange(360_000) + 0.5) * 2 * np.pi / 360_000
    h = gs.hd_scores(even, np.exp(kappa * np.cos(even[:, None] - mu)), rayleigh=False)
    np.testing.assert_allclose(h["mvl"], i1(kappa) / i0(kappa), atol=1e-9, rtol=0)


def test_binning_correction_matters_for_coarse_bins(rng):
    th = rng.uniform(0, 2 * np.pi, 200_000)
    act = np.exp(2.0 * np.cos(th))
    truth = i1(2.0) / i0(2.0)
    raw = gs.hd_scores(th, act, bins=12, correct_binning=False)["mvl"]
    fixed = gs.hd_scores(th, act, bins=12)["mvl"]
    assert abs(fixed - truth) < 2e-3 < abs(raw - truth)


def test_untuned_units_have_small_mvl_and_large_p(rng):
    th = rng.uniform(0, 2 * np.pi, 5000)
    h = gs.hd_scores(th, rng.uniform(0, 1, (5000, 50)))
    assert h["mvl"].max() < 0.1
    assert np.median(h["rayleigh_p"]) > 0.2
    tuned = gs.hd_scores(th, np.exp(np.cos(th)))
    assert tuned["rayleigh_p"] < 1e-10


def test_negative_tuning_is_shifted_to_zero_minimum(rng):
    th = rng.uniform(0, 2 * np.pi, 50_000)
    a = np.exp(np.cos(th))
    # Any curve with negative values is moved to a minimum of 0, so the offset drops out.
    h10, h20 = gs.hd_scores(th, a - 10.0), gs.hd_scores(th, a - 20.0)
    assert h10["mvl"] == pytest.approx(h20["mvl"], abs=1e-9)
    curve = h10["tuning"] - np.nanmin(h10["tuning"])
    z = np.sum(curve * np.exp(1j * h10["bin_centres"])) / curve.sum()
    width = 2 * np.pi / 36
    assert h10["mvl"] == pytest.approx(abs(z) * (width / 2) / np.sin(width / 2), abs=1e-12)


def test_skaggs_information_analytic_values():
    occ = np.ones((4, 4))
    half = np.zeros((4, 4))
    half[:, :2] = 1.0
    one = np.zeros((4, 4))
    one[0, 0] = 3.0
    info = gs.spatial_information(np.stack([half, one, np.ones((4, 4))]), occ)
    np.testing.assert_allclose(info, [1.0, 4.0, 0.0], atol=1e-12)  # log2(2), log2(16), uniform


def test_skaggs_information_matches_formula_with_unvisited_bins(rng):
    lam = rng.uniform(0, 3, (5, 5))
    occ = rng.integers(0, 20, (5, 5)).astype(float)
    lam[occ == 0] = np.nan
    p = occ / occ.sum()
    mean = np.nansum(p * lam)
    ref = sum(p[i] * lam[i] / mean * np.log2(lam[i] / mean) for i in zip(*np.nonzero(occ), strict=True) if lam[i] > 0)
    assert gs.spatial_information(lam, occ) == pytest.approx(ref, rel=1e-12)


def test_information_of_zero_map_is_nan():
    assert np.isnan(gs.spatial_information(np.zeros((3, 3)), np.ones((3, 3))))
