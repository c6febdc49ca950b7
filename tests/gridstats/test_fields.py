import numpy as np
import pytest

import gridstats as gs


def grid_xy(n=32):
    y, x = np.mgrid[0:n, 0:n] + 0.5
    return x, y


def test_field_along_one_wall_scores_high():
    x, y = grid_xy()
    b = gs.border_scores(np.exp(-x / 2.0))  # decays away from the left wall (x = 0)
    assert b["border_cm"] == 1.0
    assert b["border"] > 0.8


def test_central_field_scores_minus_one():
    x, y = grid_xy()
    b = gs.border_scores(np.exp(-((x - 16) ** 2 + (y - 16) ** 2) / (2 * 3.0**2)))
    assert b["border_cm"] == 0.0
    assert b["border"] == -1.0


def test_border_terms_match_hand_computation():
    # One field: the two left columns of an 8 x 8 map, rates 2 (column 0) and 1 (column 1).
    m = np.zeros((8, 8))
    m[:, 0], m[:, 1] = 2.0, 1.0
    b = gs.border_scores(m, min_area=0.0)
    # Distance from each bin centre to the nearest wall: 0.5 in column 0; in column 1, 1.5 except the
    # top and bottom bins (0.5). Rate-weighted mean over the field, divided by half the side (4 bins).
    dm = (2 * 0.5 * 8 + 1 * (0.5 * 2 + 1.5 * 6)) / (2 * 8 + 1 * 8) / 4
    assert b["border_cm"] == 1.0
    assert b["border_dm"] == pytest.approx(dm)
    assert b["border"] == pytest.approx((1 - dm) / (1 + dm))


def test_fields_are_counted_and_small_ones_dropped():
    x, y = grid_xy()
    two = np.exp(-((x - 8) ** 2 + (y - 8) ** 2) / 8.0) + np.exp(-((x - 24) ** 2 + (y - 22) ** 2) / 8.0)
    tiny = two.copy()
    tiny[30, 2] = 0.9  # a single hot bin: above threshold but too small to be a field
    labels, n = gs.field_labels(np.stack([two, tiny, np.zeros((32, 32))]))
    np.testing.assert_array_equal(n, [2, 2, 0])
    assert labels[1, 30, 2] == 0 and set(np.unique(labels[0])) == {0, 1, 2}


def test_no_field_or_constant_map_gives_nan():
    b = gs.border_scores(np.stack([np.zeros((8, 8)), np.full((8, 8), 2.0), np.full((8, 8), np.nan)]))
    assert np.isnan(b["border"]).all()


def test_coherence_separates_noise_from_smooth_maps(rng):
    x, y = grid_xy()
    smooth = np.sin(x / 4.0) + np.cos(y / 5.0)
    noise = rng.standard_normal((200, 32, 32))
    assert gs.spatial_coherence(smooth) > 0.95
    c = gs.spatial_coherence(noise)
    assert np.abs(c).max() < 0.2 and abs(c.mean()) < 0.02


def test_coherence_matches_brute_force_with_holes(rng):
    m = rng.standard_normal((6, 7)).cumsum(axis=1)
    m[2, 3] = m[0, 0] = np.nan
    a, b = [], []
    for yy in range(6):
        for xx in range(7):
            if np.isnan(m[yy, xx]):
                continue
            nb = [m[j, i] for j in range(yy - 1, yy + 2) for i in range(xx - 1, xx + 2)
                  if (j, i) != (yy, xx) and 0 <= j < 6 and 0 <= i < 7 and np.isfinite(m[j, i])]  # fmt: skip
            if nb:
                a.append(m[yy, xx])
                b.append(np.mean(nb))
    assert gs.spatial_coherence(m) == pytest.approx(np.corrcoef(a, b)[0, 1], abs=1e-12)


def test_a_near_uniform_map_is_not_a_border_map(rng):
    # Everything is above 0.3 of the peak: one "field" over the arena would give C_M = 1, d_m = 1/3 and
    # b = 0.5 (the bar). Fields over max_area = half of the map are ignored, so there is no field.
    flat = np.ones((32, 32)) + 1e-3 * rng.standard_normal((32, 32))
    signed = rng.standard_normal((32, 32))  # shifted to min 0: ~90 % of bins above 0.3 of the peak
    b = gs.border_scores(np.stack([flat, signed]))
    assert np.isnan(b["border"]).all()
    assert gs.border_scores(flat, max_area=1.0)["border"] == pytest.approx(0.5, abs=0.01)


def test_max_area_is_a_fraction_of_the_map():
    # A field over the left 15 (47 %) or 17 (53 %) of 32 columns: kept, then dropped at max_area 0.5.
    x, y = grid_xy()
    maps = np.stack([(x < 15).astype(float), (x < 17).astype(float)])
    b = gs.border_scores(maps)
    assert b["border_cm"][0] == 1.0 and np.isfinite(b["border"][0])
    assert np.isnan(b["border"][1])
    _, n = gs.field_labels(maps, max_area=0.5)
    np.testing.assert_array_equal(n, [1, 0])


def test_the_walls_are_the_edges_of_the_visited_region():
    """A robot's centre never reaches the wall: its maps have an unvisited (NaN) rim. A field along the first
    visited column is a border field, and the scores equal those of the map cropped to its visited region."""
    y, x = np.mgrid[0:28, 0:28].astype(float)
    cores = np.stack([np.exp(-x / 2.0), np.exp(-((x - 14) ** 2 + (y - 14) ** 2) / 18.0), np.exp(-(27 - y) / 3.0)])
    padded = np.full((3, 32, 32), np.nan)
    padded[:, 2:30, 2:30] = cores
    a, b = gs.border_scores(padded, min_area=0.02 * 28 * 28 / 32**2), gs.border_scores(cores)
    for k in ("border", "border_cm", "border_dm"):
        np.testing.assert_allclose(a[k], b[k], rtol=1e-12, equal_nan=True)
    assert a["border_cm"][0] == 1.0 and a["border"][0] > 0.8 and a["border"][1] == -1.0 and a["border"][2] > 0.5
    # an uneven rim (3 bins at the top, 1 at the bottom, 2 left, 1 right) crops the same way; the field
    # fractions are of the whole map, so min_area is given in the cropped map's terms
    uneven = np.full((3, 32, 31), np.nan)
    uneven[:, 3:31, 2:30] = cores
    c = gs.border_scores(uneven, min_area=0.02 * 28 * 28 / (32 * 31))
    np.testing.assert_allclose(c["border"], b["border"], rtol=1e-12, equal_nan=True)
