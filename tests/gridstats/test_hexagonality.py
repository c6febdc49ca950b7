"""Hexagonality (angular Fourier power of the SAC ring) on analytic maps, and against a brute-force DFT."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy import ndimage

import gridstats as gs
from gridstats.hexagonality import circle_radii, n_angles

N = 32


def waves(angles_deg, *, lam=9.0, n=N, rotate=0.0):
    """Sum of plane waves of period ``lam`` bins at these directions (degrees), on an n x n grid."""
    y, x = np.mgrid[0:n, 0:n].astype(np.float64)
    k = 2 * np.pi / lam
    return sum(np.cos(k * (np.cos(a) * x + np.sin(a) * y)) for a in np.radians(np.asarray(angles_deg) + rotate))


PATTERNS = {"hex": [10, 70, 130], "square": [10, 100], "stripes": [10]}


def _maps(noise, nan_frac, seed=0):
    rng = np.random.default_rng(seed)
    out = np.stack([waves(a) for a in PATTERNS.values()])
    out = out + noise * rng.standard_normal(out.shape)
    out[rng.random(out.shape) < nan_frac] = np.nan
    return out


def _split(h):
    tot = h["p2"] + h["p4"] + h["p6"]
    return h["p2"] / tot, h["p4"] / tot, h["share"]


@pytest.mark.parametrize("noise, nan_frac", [(0.0, 0.0), (0.5, 0.0), (0.0, 0.15), (0.5, 0.15)])
@pytest.mark.parametrize("nan_mode", ["exclude", "zero"])
def test_hexagons_squares_and_stripes_are_told_apart(noise, nan_frac, nan_mode):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        h = gs.hexagonality(gs.autocorrelograms(_maps(noise, nan_frac), nan_mode=nan_mode))
    s2, s4, s6 = _split(h)
    # hexagons: (almost) all of orders 2-6 at order 6; squares at order 4
    assert s6[0] > 0.95 and s4[1] > 0.95
    assert s6[1] < 0.02 and s2[0] < 0.03 and s2[1] < 0.03
    # stripes: one plane wave spreads over every even order; they alone carry order 2
    assert s2[2] > 0.2 and s2[2] == s2.max() and s6[2] < 0.5
    # a point-symmetric SAC has no odd orders
    assert np.all(h["power"][:, [0, 2, 4, 6]] < 1e-12)
    assert np.all(h["power"] >= 0) and np.all(h["power"].sum(axis=-1) <= 1 + 1e-9)


@pytest.mark.parametrize("rotate", [7.0, 23.0, 41.0])
def test_rotating_the_hexagonal_map_keeps_the_six_fold_share(rotate):
    base = gs.hexagonality(gs.autocorrelograms(waves(PATTERNS["hex"])))["share"]
    turned = gs.hexagonality(gs.autocorrelograms(waves(PATTERNS["hex"], rotate=rotate)))["share"]
    assert base > 0.95 and abs(turned - base) < 0.02


def _brute_force(sac, inner, outer, n_angles=720):
    """Each circle sampled with ndimage.map_coordinates (bilinear) at many angles; a plain DFT by sums."""
    M = sac.shape[-1]
    n = (M + 1) // 2
    radii = circle_radii(n, inner)
    radii = radii[radii <= outer * n]
    th = 2 * np.pi * np.arange(n_angles) / n_angles
    num, den = np.zeros(9), 0.0
    s = np.nan_to_num(sac)
    for r in radii:
        v = ndimage.map_coordinates(s, [n - 1 + r * np.sin(th), n - 1 + r * np.cos(th)], order=1, mode="grid-constant")
        den += r * v.var()
        for m in range(1, 9):
            c = np.sum(v * np.cos(m * th)) / n_angles
            d = np.sum(v * np.sin(m * th)) / n_angles
            num[m] += r * 2 * (c * c + d * d)
    return num[1:] / den


@pytest.mark.parametrize("outer", [0.5, 0.8, 1.0])
def test_fast_path_agrees_with_a_brute_force_dft(outer, synth):
    rng = np.random.default_rng(3)
    maps = np.concatenate([_maps(0.3, 0.1), synth.smooth_field(rng, 2, n=N, sigma=2.0)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sac = gs.autocorrelograms(maps)
    fast = gs.hexagonality(sac, outer_radius=outer)["power"]
    slow = np.stack([_brute_force(s, 0.2, outer) for s in sac])
    np.testing.assert_allclose(fast, slow, atol=2e-3, rtol=0.02)
    assert n_angles(N) % 12 == 0 and n_angles(N) >= 2 * np.pi * N


def test_per_unit_outer_radius_batches_and_nan():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sac = gs.autocorrelograms(_maps(0.2, 0.0))
        const = gs.autocorrelograms(np.ones((1, N, N)))
    outer = np.array([0.5, 1.0, np.nan])
    h = gs.hexagonality(sac, outer_radius=outer)
    for i, o in enumerate(outer[:2]):
        one = gs.hexagonality(sac[i], outer_radius=o)
        assert one["share"].shape == () and one["share"] == h["share"][i]
    assert np.isnan(h["share"][2]) and np.isnan(h["p6"][2])
    assert np.isnan(gs.hexagonality(const)["share"]).all()
    # leading axes are kept
    assert gs.hexagonality(np.stack([sac, sac]))["power"].shape == (2, 3, 8)


def test_bad_input_is_one_clear_error():
    with pytest.raises(gs.GridstatsInputError, match="odd side"):
        gs.hexagonality(np.zeros((4, 4)))
    with pytest.raises(gs.GridstatsInputError, match="inner_radius"):
        gs.hexagonality(np.zeros((5, 5)), inner_radius=1.5)
    with pytest.raises(gs.GridstatsInputError, match="outer_radius"):
        gs.hexagonality(np.zeros((3, 5, 5)), outer_radius=[0.5, 0.6])


def test_score_table_has_the_hexagonality_beside_gridness(synth):
    rng = np.random.default_rng(1)
    pos, _ = synth.random_walk(40_000, rng)
    x, y = pos[:, 0], pos[:, 1]
    act = np.stack([synth.hex_grid(x, y, 1.2), synth.square_grid(x, y, 1.2), np.cos(2 * np.pi * x / 1.2)], axis=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t = gs.score(pos, None, act, bins=32, extent=synth.EXTENT)
    names = t.column_names
    assert names.index("hex_p2") > names.index("score_60")
    col = {k: np.asarray(t[k]) for k in ("hex_p2", "hex_p4", "hex_p6", "hex_share", "mask_60")}
    assert col["hex_share"][0] > 0.9 and col["hex_share"][1] < 0.1
    assert col["hex_p4"][1] > 5 * col["hex_p6"][1] and col["hex_p2"][2] > col["hex_p2"][:2].max()
    # the table's columns are hexagonality() on the unit's gridness annulus
    maps = gs.ratemaps(pos, act, bins=32, extent=synth.EXTENT)
    h = gs.hexagonality(gs.autocorrelograms(maps), outer_radius=col["mask_60"])
    np.testing.assert_allclose(col["hex_share"], h["share"], rtol=1e-9)


def test_blends_are_graded():
    """A hexagon whose one wave grows into stripes: the six-fold share falls steadily, order 2 rises."""
    alphas = [0.0, 0.5, 1.0, 2.0, 4.0, 100.0]
    maps = np.stack([waves(PATTERNS["hex"]) + a * waves([10]) for a in alphas])
    h = gs.hexagonality(gs.autocorrelograms(maps))
    assert h["share"][0] > 0.95 and np.all(np.diff(h["share"]) < 0) and np.all(np.diff(h["p2"]) > 0)
    stripes = gs.hexagonality(gs.autocorrelograms(waves([10])))["share"]
    assert abs(h["share"][-1] - stripes) < 0.01
