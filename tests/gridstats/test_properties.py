import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import gridstats as gs

maps_strategy = hnp.arrays(
    np.float64, st.tuples(st.integers(1, 3), st.integers(4, 12)).map(lambda t: (t[0], t[1], t[1])),
    elements=st.floats(-5, 5, allow_nan=False, width=64),
)  # fmt: skip


@settings(max_examples=25, deadline=None)
@given(st.integers(10, 300), st.integers(1, 4), st.integers(2, 9), st.integers(0, 2**31 - 1))
def test_ratemap_shapes_and_nan_exactly_where_unvisited(T, U, n, seed):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, 1, (T, 2))
    maps, occ = gs.ratemaps(pos, rng.standard_normal((T, U)), bins=n, extent=((0, 1), (0, 1)), return_occupancy=True)
    assert maps.shape == (U, n, n) and occ.shape == (n, n) and occ.sum() == T
    np.testing.assert_array_equal(np.isnan(maps), np.broadcast_to(occ == 0, maps.shape))


@settings(max_examples=25, deadline=None)
@given(maps_strategy, st.floats(0.1, 10), st.floats(-3, 3), st.integers(0, 2**31 - 1))
def test_sac_shape_symmetry_and_affine_invariance(m, scale, offset, seed):
    rng = np.random.default_rng(seed)
    m = m + rng.standard_normal(m.shape) * 1e-3  # no exactly constant overlaps
    m[:, 0, 0] = np.nan
    sac = gs.autocorrelograms(m)
    n = m.shape[-1]
    assert sac.shape == m.shape[:-2] + (2 * n - 1, 2 * n - 1)
    np.testing.assert_allclose(sac, sac[..., ::-1, ::-1], atol=1e-9)
    assert np.all(np.abs(sac[np.isfinite(sac)]) <= 1.0)
    # Not 1e-9: on a nearly constant map with one outlier, the overlaps of a few bins that miss the
    # outlier have a variance ~1e-4 of the map's, and the FFT sums leave ~5e-7 of rounding there
    # (measured; smooth maps match a direct double loop to 1e-9 in test_autocorr).
    np.testing.assert_allclose(gs.autocorrelograms(scale * m + offset), sac, atol=2e-6)


@settings(max_examples=15, deadline=None)
@given(st.integers(8, 20), st.floats(0.1, 10), st.floats(0.5, 3), st.integers(0, 2**31 - 1))
def test_gridness_invariant_to_transposition_and_scaling(n, scale, sigma, seed):
    from scipy import ndimage

    rng = np.random.default_rng(seed)
    m = ndimage.gaussian_filter(rng.standard_normal((2, n, n)), (0, sigma, sigma))
    m[1, rng.random((n, n)) < 0.1] = np.nan
    g = gs.grid_scores(m)
    gt = gs.grid_scores(np.swapaxes(m, -1, -2))
    gsc = gs.grid_scores(scale * m - 2.0)
    for k in ("score_60", "score_90"):
        np.testing.assert_allclose(gt[k], g[k], atol=1e-9)
        np.testing.assert_allclose(gsc[k], g[k], atol=1e-7)
