import numpy as np
import pytest

import gridstats as gs
from gridstats import GridstatsInputError, GridstatsWarning
from gridstats.ratemaps import default_extent


def brute_ratemap(pos, act, n, extent):
    """Independent per-unit loop over samples."""
    (x0, x1), (y0, y1) = extent
    U = act.shape[1]
    s = np.zeros((U, n, n))
    c = np.zeros((U, n, n))
    for t in range(pos.shape[0]):
        ix = min(int((pos[t, 0] - x0) / (x1 - x0) * n), n - 1)
        iy = min(int((pos[t, 1] - y0) / (y1 - y0) * n), n - 1)
        for u in range(U):
            if np.isfinite(act[t, u]):
                s[u, iy, ix] += act[t, u]
                c[u, iy, ix] += 1
    with np.errstate(invalid="ignore"):
        return np.where(c > 0, s / np.where(c > 0, c, 1), np.nan), c


def test_hand_example_row_is_y():
    pos = np.array([[0.1, 0.1], [0.9, 0.9], [0.9, 0.8], [0.8, 0.2]])
    m, occ = gs.ratemaps(pos, np.array([1.0, 2.0, 4.0, 5.0]), bins=2, extent=((0, 1), (0, 1)), return_occupancy=True)
    # row 0 = low y, column 1 = high x
    np.testing.assert_array_equal(m, [[1.0, 5.0], [np.nan, 3.0]])
    np.testing.assert_array_equal(occ, [[1, 1], [0, 2]])


def test_matches_brute_force_with_nan_activations(rng):
    pos = rng.uniform(-1, 1, (400, 2))
    act = rng.standard_normal((400, 3))
    act[rng.random(act.shape) < 0.1] = np.nan
    with pytest.warns(GridstatsWarning, match="activations"):
        m = gs.ratemaps(pos, act, bins=5, extent=((-1, 1), (-1, 1)))
    ref, _ = brute_ratemap(pos, act, 5, ((-1, 1), (-1, 1)))
    np.testing.assert_allclose(m, ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(np.isnan(m), np.isnan(ref))


def test_float32_input_matches_float64(rng):
    pos = rng.uniform(-3.2, 3.2, (50_000, 2))
    act = rng.standard_normal((50_000, 4)).astype(np.float32)
    m32 = gs.ratemaps(pos, act, bins=16)
    m64 = gs.ratemaps(pos, act.astype(np.float64), bins=16)
    np.testing.assert_allclose(m32, m64, atol=1e-6)


def test_episodes_shape_and_default_extent(rng):
    pos = rng.uniform(0, 2, (4, 100, 2))
    act = rng.standard_normal((4, 100, 7))
    m = gs.ratemaps(pos, act, bins=(4, 6))
    assert m.shape == (7, 4, 6)
    ext = default_extent(pos)
    np.testing.assert_allclose(ext, [[pos[..., 0].min(), pos[..., 0].max()], [pos[..., 1].min(), pos[..., 1].max()]])
    ref, _ = brute_ratemap(pos.reshape(-1, 2), act.reshape(-1, 7), 4, ext)
    np.testing.assert_allclose(gs.ratemaps(pos, act, bins=4), ref, atol=1e-12)


def test_outside_and_nonfinite_samples_are_dropped_with_warning():
    pos = np.array([[0.5, 0.5], [2.0, 0.5], [np.nan, 0.1]])
    act = np.array([1.0, 100.0, 100.0])
    with pytest.warns(GridstatsWarning):
        m = gs.ratemaps(pos, act, bins=2, extent=((0, 1), (0, 1)))
    assert np.nansum(m) == 1.0


def test_smoothing_keeps_constant_maps_and_holes():
    m = np.full((10, 10), 3.0)
    m[2:4, 5:8] = np.nan
    s = gs.smooth_maps(m, sigma=1.5)
    np.testing.assert_array_equal(np.isnan(s), np.isnan(m))
    np.testing.assert_allclose(s[~np.isnan(s)], 3.0)


def test_smoothing_matches_direct_normalised_convolution(rng):
    m = rng.standard_normal((6, 7))
    m[1, 2] = np.nan
    s = gs.smooth_maps(m, sigma=1.0)
    iy, ix = np.mgrid[0:6, 0:7]
    num = den = 0.0
    for y in range(6):
        for x in range(7):
            if np.isfinite(m[y, x]):
                w = np.exp(-((iy - y) ** 2 + (ix - x) ** 2) / 2.0)
                num = num + w * m[y, x]
                den = den + w
    ref = np.where(np.isnan(m), np.nan, num / den)
    # scipy truncates the kernel at 4 sigma: a bounded, tiny difference
    np.testing.assert_allclose(s, ref, atol=1e-3)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"bins": 1}, "bins"),
        ({"extent": ((1, 0), (0, 1))}, "extent"),
        ({"min_occupancy": 0}, "min_occupancy"),
    ],
)
def test_bad_options_raise_typed_errors(kwargs, match):
    with pytest.raises(GridstatsInputError, match=match):
        gs.ratemaps(np.zeros((3, 2)), np.zeros(3), **kwargs)


def test_shape_mismatch_names_both_shapes():
    with pytest.raises(GridstatsInputError, match=r"activations of shape \(5,\)"):
        gs.ratemaps(np.zeros((5, 2)), np.zeros((4, 3)))
