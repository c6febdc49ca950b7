import numpy as np
import pytest
from scipy import ndimage, signal

import gridstats as gs
from gridstats.gridness import ANGLES


def brute_ring_correlations(sac, correlation="deepmind"):
    """DeepMind's get_grid_scores_for_mask, written out with ndimage.rotate for every angle."""
    M = sac.shape[-1]
    n = (M + 1) // 2
    off = np.arange(M) - (n - 1)
    d = np.hypot(*np.meshgrid(off, off, indexing="ij"))
    s = np.nan_to_num(sac)
    rots = [ndimage.rotate(s, a, reshape=False) for a in ANGLES]
    out = np.zeros((10, 7))
    for k, outer in enumerate(np.linspace(0.4, 1.0, 10)):
        mask = ((d <= outer * n) & ~(d <= 0.2 * n)).astype(float)
        area = mask.sum()
        mean = (s * mask).sum() / area
        c = (s - mean) * mask
        var = (c**2).sum() / area + 1e-5
        for j, r in enumerate(rots):
            if correlation == "deepmind":
                out[k, j] = (c * (r - mean) * mask).sum() / area / var
            else:
                out[k, j] = np.corrcoef(s[mask > 0], r[mask > 0])[0, 1]
    return out


def deepmind_sac(seq1):
    """DeepMind's GridScorer.calculate_sac (grid-cells scores.py), transcribed line by line.

    Independent of gridstats: direct convolutions of the raw map (NaN read as 0, all bins counted), and
    NaN/inf correlations set to 0 (DeepMind's nan_to_num; its inf would be 1.8e308, never met here).
    """
    def filter2(b, x):
        return signal.convolve2d(x, np.rot90(b, 2), mode="full")

    seq1 = np.nan_to_num(seq1)
    seq2 = seq1
    ones = np.ones(seq1.shape)
    with np.errstate(invalid="ignore", divide="ignore"):
        seq1_x_seq2 = filter2(seq1, seq2)
        sum_seq1 = filter2(seq1, ones)
        sum_seq2 = filter2(ones, seq2)
        sum_seq1_sq = filter2(np.square(seq1), ones)
        sum_seq2_sq = filter2(ones, np.square(seq2))
        n_bins = filter2(ones, ones)
        n_bins_sq = np.square(n_bins)
        std_seq1 = np.power(sum_seq1_sq / n_bins - np.square(sum_seq1) / n_bins_sq, 0.5)
        std_seq2 = np.power(sum_seq2_sq / n_bins - np.square(sum_seq2) / n_bins_sq, 0.5)
        covar = seq1_x_seq2 / n_bins - sum_seq1 * sum_seq2 / n_bins_sq
        x_coef = covar / (std_seq1 * std_seq2)
    return np.where(np.isfinite(x_coef), x_coef, 0.0)


def deepmind_scores(m):
    """Full DeepMind GridScorer.get_scores semantics: its SAC, 7 rotations, 10 annuli, max."""
    corr = brute_ring_correlations(deepmind_sac(m))
    c = dict(zip(ANGLES, corr.T, strict=True))
    s60 = (c[60] + c[120]) / 2 - (c[30] + c[90] + c[150]) / 3
    s90 = c[90] - (c[45] + c[135]) / 2
    return s60.max(), s90.max()


def place_fields(n, sigmas, holes=False):
    """Noise-free Gaussian fields on n x n bins (tails down to ~1e-40, where FFT sums lose all digits)."""
    y, x = np.mgrid[0:n, 0:n] + 0.5
    m = np.stack([np.exp(-((x - 0.55 * n) ** 2 + (y - 0.4 * n) ** 2) / (2 * s**2)) for s in sigmas])
    if holes:
        m[0, :4, :6] = np.nan
    return m


@pytest.fixture
def smooth_maps(rng):
    m = ndimage.gaussian_filter(rng.standard_normal((3, 13, 13)), (0, 1.5, 1.5))
    m[1, :3, :4] = np.nan
    m[2, rng.random((13, 13)) < 0.2] = np.nan
    return m


@pytest.mark.parametrize("correlation", ["deepmind", "pearson"])
def test_ring_correlations_match_ndimage_rotate(smooth_maps, correlation):
    sac = gs.autocorrelograms(smooth_maps)
    rc = gs.ring_correlations(sac, correlation=correlation)
    for i in range(3):
        np.testing.assert_allclose(rc[i], brute_ring_correlations(sac[i], correlation), atol=1e-9, rtol=0)


def test_ring_correlations_match_on_a_32_bin_sac(rng):
    m = ndimage.gaussian_filter(rng.standard_normal((32, 32)), 2.0)
    sac = gs.autocorrelograms(m)
    np.testing.assert_allclose(gs.ring_correlations(sac), brute_ring_correlations(sac), atol=1e-9, rtol=0)


@pytest.mark.parametrize("which", ["smooth", "place20", "place32"])
def test_grid_scores_reproduce_deepmind(smooth_maps, synth, which):
    if which == "smooth":
        maps = smooth_maps
    elif which == "place20":
        maps = place_fields(20, [2.0, 1.2], holes=True)  # DeepMind: score_90 0.775 and 0.736
    else:
        X, Y = synth.bin_centres(32)
        maps = np.exp(-((X - 0.5) ** 2 + (Y + 0.4) ** 2) / (2 * 0.6**2))[None]  # DeepMind: score_90 0.759
    sac = gs.autocorrelograms(maps, nan_mode="zero")
    g = gs.grid_scores(maps, nan_mode="zero")
    for i in range(len(maps)):
        np.testing.assert_allclose(sac[i], deepmind_sac(maps[i]), atol=1e-9, rtol=0)
        s60, s90 = deepmind_scores(maps[i])
        assert g["score_60"][i] == pytest.approx(s60, abs=1e-9)
        assert g["score_90"][i] == pytest.approx(s90, abs=1e-9)
    if which != "smooth":
        # DeepMind's +-1 at the outer shifts (tiny but non-zero overlap variance) set these scores.
        assert (g["score_90"] > 0.7).all()


def test_min_max_variant_follows_its_formula(smooth_maps):
    sac = gs.autocorrelograms(smooth_maps)
    c = dict(zip(ANGLES, np.moveaxis(gs.ring_correlations(sac), -1, 0), strict=True))
    s60 = (np.minimum(c[60], c[120]) - np.maximum(np.maximum(c[30], c[90]), c[150])).max(axis=-1)
    g = gs.grid_scores(smooth_maps, sac=sac, min_max=True)
    np.testing.assert_allclose(g["score_60"], s60, atol=1e-12)


@pytest.mark.parametrize("spacing", [1.0, 1.4, 2.0, 2.6])
@pytest.mark.parametrize("orientation, phase", [(0.0, (0.0, 0.0)), (13.0, (0.3, -0.7)), (41.0, (-1.1, 0.45))])
def test_hexagonal_grids_score_high_and_recover_spacing_and_orientation(synth, spacing, orientation, phase):
    X, Y = synth.bin_centres(32)
    m = synth.hex_grid(X, Y, spacing, orientation, phase=phase)
    g = gs.grid_scores(m, extent=synth.EXTENT)
    assert g["score_60"] > 1.0
    assert g["score_60"] > g["score_90"] + 0.4
    bin_size = 6.4 / 32
    assert abs(g["spacing"] - spacing) <= bin_size
    diff = (g["orientation"] - orientation + 30) % 60 - 30
    assert abs(diff) <= 4.0
    assert g["n_peaks"] == 6


@pytest.mark.parametrize("spacing", [1.2, 2.0])
def test_square_grids_score_high_on_90_and_low_on_60(synth, spacing):
    X, Y = synth.bin_centres(32)
    g = gs.grid_scores(synth.square_grid(X, Y, spacing, 20.0), extent=synth.EXTENT)
    assert g["score_90"] > 1.0
    assert g["score_60"] < 0.1


def test_place_field_band_and_noise_score_low(synth, rng):
    X, Y = synth.bin_centres(32)
    place = np.exp(-((X - 0.5) ** 2 + (Y + 0.4) ** 2) / (2 * 0.6**2))
    band = np.cos(2 * np.pi * (np.cos(0.4) * X + np.sin(0.4) * Y) / 1.5)
    noise = rng.standard_normal((32, 32))
    g = gs.grid_scores(np.stack([place, band, noise]))
    assert (g["score_60"] < 0.3).all()
    # Well below a square grid's 90-degree score (> 1, above). The place field's 0.31 comes from the SAC
    # inside the overlaps that have a defined variance; DeepMind's nan_mode="zero" gives it 0.76 (tested
    # against the transcription above), from +-1 values at the outer shifts.
    assert (g["score_90"] < 0.4).all()
    z = gs.grid_scores(np.stack([band, noise]), nan_mode="zero")
    assert (z["score_60"] < 0.3).all() and (z["score_90"] < 0.4).all()


def test_nan_holes_are_scored_not_propagated(synth):
    X, Y = synth.bin_centres(32)
    m = synth.hex_grid(X, Y, 1.6, 10.0)
    m[5:9, 20:26] = np.nan
    g = gs.grid_scores(m)
    assert g["score_60"] > 0.8


def test_degenerate_maps_give_nan_with_one_warning():
    m = np.stack([np.zeros((8, 8)), np.full((8, 8), np.nan)])
    with pytest.warns(gs.GridstatsWarning, match="grid scores are NaN"):
        g = gs.grid_scores(m)
    assert np.isnan(g["score_60"]).all() and np.isnan(g["score_90"]).all()


def test_tiny_maps_give_nan_not_an_error():
    with pytest.warns(gs.GridstatsWarning):
        g = gs.grid_scores(np.array([[1.0, 2.0], [3.0, 5.0]]))
    assert np.isnan(g["score_60"]) and np.isnan(g["score_90"])


def test_threads_do_not_change_results(rng):
    m = ndimage.gaussian_filter(rng.standard_normal((100, 16, 16)), (0, 1, 1))
    a, b = gs.grid_scores(m, workers=1), gs.grid_scores(m, workers=2)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])


def test_non_square_maps_are_rejected():
    with pytest.raises(gs.GridstatsInputError, match="square"):
        gs.grid_scores(np.zeros((8, 9)))


def test_row_median_helper_matches_numpy(rng):
    import warnings

    from gridstats.peaks import _row_nanmedian

    x = rng.random((500, 6))
    x[rng.random(x.shape) < 0.4] = np.nan
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN rows
        ref = np.nanmedian(x, axis=1)
    np.testing.assert_allclose(_row_nanmedian(x), ref, equal_nan=True)


def test_rectangular_arena_gives_metric_orientation_and_spacing_with_a_warning():
    # A hexagonal grid (0.3 m, 20 degrees) in a 2 m x 1 m arena on 32 x 32 bins: bins are 6.25 x 3.125 cm.
    n, (Lx, Ly), lam, theta = 32, (2.0, 1.0), 0.3, 20.0
    X, Y = np.meshgrid((np.arange(n) + 0.5) * Lx / n, (np.arange(n) + 0.5) * Ly / n)
    k = 4 * np.pi / (np.sqrt(3) * lam)
    m = sum(np.cos(k * (np.cos(np.radians(theta + 30 + 60 * j)) * X + np.sin(np.radians(theta + 30 + 60 * j)) * Y))
            for j in range(3))  # fmt: skip
    with pytest.warns(gs.GridstatsWarning, match="not square"):
        g = gs.grid_scores(m, extent=((0, Lx), (0, Ly)))
    assert abs((g["orientation"] - theta + 30) % 60 - 30) <= 2.0  # was 35.9 degrees, in bin units
    assert abs(g["spacing"] - lam) <= Ly / n
    assert g["n_peaks"] == 6


def test_score_with_non_square_bins_gives_nan_gridness_and_other_scores(synth, rng):
    pos, hd = synth.random_walk(20_000, rng)
    wall = np.exp(-(pos[:, 0] + 3.2) / 0.5)[:, None] + 0.05 * rng.standard_normal((20_000, 1))
    with pytest.warns(gs.GridstatsWarning, match="16 x 24 bins are not square") as rec:
        t = gs.score(pos, hd, wall, bins=(16, 24), extent=synth.EXTENT)
    assert sum("not square" in str(w.message) for w in rec) == 1
    assert np.isnan(np.asarray(t["score_60"])).all() and np.isnan(np.asarray(t["orientation"])).all()
    assert np.asarray(t["border"])[0] > 0.5 and t["class"].to_pylist() == ["border"]
