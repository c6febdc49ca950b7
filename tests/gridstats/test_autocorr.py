import numpy as np
import pytest

import gridstats as gs
from gridstats import GridstatsWarning


def brute_sac(m, *, zero=False, min_overlap=2, tol=1e-8):
    """Direct double loop over shifts and bins: Pearson over the pairs of visited bins."""
    if zero:
        m = np.nan_to_num(m)
    ny, nx = m.shape
    v = np.isfinite(m)
    sd = m[v].std()
    out = np.full((2 * ny - 1, 2 * nx - 1), np.nan)
    for dy in range(-(ny - 1), ny):
        for dx in range(-(nx - 1), nx):
            a, b = [], []
            for y in range(ny):
                for x in range(nx):
                    y2, x2 = y + dy, x + dx
                    if 0 <= y2 < ny and 0 <= x2 < nx and v[y, x] and v[y2, x2]:
                        a.append(m[y, x])
                        b.append(m[y2, x2])
            a, b = np.array(a), np.array(b)
            if a.size < min_overlap:
                continue
            a0, b0 = a - a.mean(), b - b.mean()
            if (a0**2).mean() <= tol * sd**2 or (b0**2).mean() <= tol * sd**2:
                continue
            out[ny - 1 + dy, nx - 1 + dx] = (a0 * b0).sum() / np.sqrt((a0**2).sum() * (b0**2).sum())
    if zero:
        out = np.nan_to_num(out)
    return out


@pytest.fixture
def maps(rng):
    m = rng.standard_normal((3, 9, 11)) + np.linspace(0, 2, 11)
    m[1, 2:4, 3:7] = np.nan  # a hole
    m[2, rng.random((9, 11)) < 0.3] = np.nan  # scattered unvisited bins
    return m


def test_matches_brute_force_with_and_without_holes(maps):
    sac = gs.autocorrelograms(maps)
    for i in range(3):
        ref = brute_sac(maps[i])
        np.testing.assert_array_equal(np.isnan(sac[i]), np.isnan(ref))
        np.testing.assert_allclose(sac[i], ref, atol=1e-9, rtol=0)


def test_zero_mode_matches_zero_filled_brute_force(maps):
    sac = gs.autocorrelograms(maps, nan_mode="zero")
    for i in range(3):
        np.testing.assert_allclose(sac[i], brute_sac(maps[i], zero=True), atol=1e-9, rtol=0)


def test_holes_change_the_result_between_modes(maps):
    # NaN-aware and DeepMind's zero-filling agree without holes and differ with them.
    a, b = gs.autocorrelograms(maps, nan_mode="exclude"), gs.autocorrelograms(maps, nan_mode="zero")
    np.testing.assert_allclose(np.nan_to_num(a[0]), b[0], atol=1e-9)
    assert np.nanmax(np.abs(a[1] - b[1])) > 0.05


def test_min_overlap_blanks_outer_shifts(maps):
    sac = gs.autocorrelograms(maps[0], min_overlap=20)
    ref = brute_sac(maps[0], min_overlap=20)
    np.testing.assert_array_equal(np.isnan(sac), np.isnan(ref))
    assert np.isnan(sac[0, 0]) and sac[8, 10] == pytest.approx(1.0)


def test_constant_and_empty_maps_give_nan_and_one_warning():
    m = np.stack([np.ones((5, 5)), np.full((5, 5), np.nan)])
    with pytest.warns(GridstatsWarning, match="2 of 2 maps"):
        sac = gs.autocorrelograms(m)
    assert np.isnan(sac).all()
