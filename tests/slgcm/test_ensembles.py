"""Cell ensembles against Eq. 1 and Eq. 2 of Banino et al. 2018, computed independently with NumPy/SciPy."""

import math

import numpy as np
import pytest
import torch

from slgcm.errors import ConfigError
from slgcm.model.cells import HeadDirectionCells, PlaceCells

EXTENT = [[-3.2, 3.2], [-1.0, 2.0]]


def _softmax(v):
    """Softmax over the last axis in float64, the independent reference for the ensembles."""
    e = np.exp(v - v.max(-1, keepdims=True))
    return e / e.sum(-1, keepdims=True)


def test_place_centres_uniform_in_extent_and_seeded():
    a = PlaceCells(2000, 0.1, EXTENT, seed=0)
    b = PlaceCells(2000, 0.1, EXTENT, seed=0)
    c = PlaceCells(2000, 0.1, EXTENT, seed=1)
    x, y = a.centres[:, 0].numpy(), a.centres[:, 1].numpy()
    assert torch.equal(a.centres, b.centres)
    assert not torch.equal(a.centres, c.centres)
    assert x.min() >= -3.2 and x.max() <= 3.2 and y.min() >= -1.0 and y.max() <= 2.0
    # Uniformity: 10 equal bins per axis hold 200 ± 4·sqrt(200·0.9) centres each.
    for v, lo, hi in ((x, -3.2, 3.2), (y, -1.0, 2.0)):
        counts = np.histogram(v, bins=10, range=(lo, hi))[0]
        assert np.all(np.abs(counts - 200) < 4 * np.sqrt(200 * 0.9)), counts


def test_place_softmax_targets_equal_eq1():
    pc = PlaceCells(64, 0.3, EXTENT, seed=3)
    pos = np.random.default_rng(0).uniform(-1, 1, size=(5, 7, 2))
    got = pc.code(torch.as_tensor(pos, dtype=torch.float32)).numpy()
    c = pc.centres.numpy().astype(np.float64)
    d2 = ((pos[..., None, :] - c) ** 2).sum(-1)
    g = np.exp(-d2 / (2 * 0.3**2))
    want = g / g.sum(-1, keepdims=True)
    np.testing.assert_allclose(got, want, atol=1e-6)
    np.testing.assert_allclose(got.sum(-1), 1.0, atol=1e-6)


@pytest.mark.parametrize("targets", ["softmax", "dos", "onehot"])
def test_place_targets_stay_float32_under_bf16_autocast(targets):
    # bf16 autocast would run the distance product in bfloat16 and move the targets by up to 1.0
    pc = PlaceCells(256, 0.35 if targets == "dos" else 0.03, [[-3.2, 3.2], [-3.2, 3.2]], seed=0, targets=targets)
    pos = torch.rand(500, 2) * 6.4 - 3.2
    want = pc.code(pos)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        got = pc.code(pos)
    assert got.dtype == torch.float32
    torch.testing.assert_close(got, want, rtol=0, atol=0)


@pytest.mark.parametrize("extent", [[[-3.2, 3.2], [-3.2, 3.2]], [[0.0, 6.4], [0.0, 6.4]]])
def test_narrow_place_targets_equal_eq1_in_float64(extent):
    # the fast preset's width, 0.029 m in a 6.4 m arena: the expanded product's rounding is stated as ~1e-3
    pc = PlaceCells(256, 0.01, extent, seed=0, sigma_ref_side_m=2.2)
    pos = np.random.default_rng(3).uniform(extent[0][0], extent[0][1], size=(4000, 2)).astype(np.float32)
    got = pc.code(torch.as_tensor(pos)).numpy()
    d2 = ((pos.astype(np.float64)[:, None, :] - pc.centres.numpy().astype(np.float64)) ** 2).sum(-1)
    np.testing.assert_allclose(got, _softmax(-d2 / (2 * pc.sigma_m**2)), atol=1e-3)


def test_place_dos_targets_match_sorscher_definition():
    pc = PlaceCells(50, 0.2, EXTENT, seed=4, targets="dos", surround_scale=2.0)
    pos = np.random.default_rng(1).uniform(-1, 1, size=(30, 2))
    got = pc.code(torch.as_tensor(pos, dtype=torch.float32)).numpy()
    d2 = ((pos[:, None, :] - pc.centres.numpy()) ** 2).sum(-1)

    raw = _softmax(-d2 / (2 * 0.04)) - _softmax(-d2 / (2 * 2.0 * 0.04))
    raw = raw - raw.min(-1, keepdims=True)
    want = raw / raw.sum(-1, keepdims=True)
    np.testing.assert_allclose(got, want, atol=1e-5)
    assert got.min() >= 0


def test_dos_with_a_wide_surround_matches_the_unclamped_definition():
    # the exponent floor (−60 below the row maximum) must apply after the division by surround_scale
    pc = PlaceCells(256, 0.5, [[-3.2, 3.2], [-3.2, 3.2]], seed=6, targets="dos", surround_scale=8.0)
    pos = np.random.default_rng(7).uniform(-3.2, 3.2, size=(300, 2)).astype(np.float32)
    got = pc.code(torch.as_tensor(pos)).numpy()
    d2 = ((pos.astype(np.float64)[:, None, :] - pc.centres.numpy().astype(np.float64)) ** 2).sum(-1)

    raw = _softmax(-d2 / (2 * 0.25)) - _softmax(-d2 / (2 * 8.0 * 0.25))
    raw = raw - raw.min(-1, keepdims=True)
    np.testing.assert_allclose(got, raw / raw.sum(-1, keepdims=True), atol=1e-6)


def test_place_onehot_is_nearest_centre():
    pc = PlaceCells(40, 0.2, EXTENT, seed=5, targets="onehot")
    pos = np.random.default_rng(2).uniform(-1, 1, size=(100, 2))
    got = pc.code(torch.as_tensor(pos, dtype=torch.float32)).numpy()
    nearest = np.argmin(np.linalg.norm(pos[:, None] - pc.centres.numpy(), axis=-1), axis=-1)
    np.testing.assert_array_equal(got.argmax(-1), nearest)
    np.testing.assert_array_equal(got.sum(-1), 1.0)


def test_sigma_scales_with_arena_side():
    pc = PlaceCells(8, 0.01, [[-3.2, 3.2], [-3.2, 3.2]], seed=0, sigma_ref_side_m=2.2)
    assert pc.sigma_m == pytest.approx(0.01 * 6.4 / 2.2)


def test_hd_targets_equal_eq2_von_mises_posterior():
    hd = HeadDirectionCells(12, 20.0, seed=8)
    mu = hd.directions.numpy()
    assert mu.min() >= -math.pi and mu.max() < math.pi
    theta = np.random.default_rng(3).uniform(-math.pi, math.pi, size=(4, 9))
    got = hd.code(torch.as_tensor(theta, dtype=torch.float32)).numpy()
    # Independent: the von Mises densities exp(κ cos(θ − μ)) / (2π I0(κ)), normalised over the cells.
    dens = np.exp(20.0 * np.cos(theta[..., None] - mu)) / (2 * np.pi * np.i0(20.0))
    np.testing.assert_allclose(got, dens / dens.sum(-1, keepdims=True), atol=1e-5)


def test_place_and_hd_draws_are_independent_streams():
    pc, hd = PlaceCells(6, 0.1, [[0, 1], [0, 1]], seed=0), HeadDirectionCells(12, 20.0, seed=0)
    first_uniforms = (hd.directions.numpy() + math.pi) / (2 * math.pi)
    assert not np.allclose(np.sort(first_uniforms[:12]), np.sort(pc.centres.numpy().ravel()[:12]))


def test_decoders():
    pc = PlaceCells(4, 0.1, [[0, 1], [0, 1]], seed=0)
    pc.centres.copy_(torch.tensor([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]))
    probs = torch.tensor([[0.5, 0.3, 0.15, 0.05]])
    np.testing.assert_allclose(pc.decode(probs, k=2).numpy(), [[0.5, 0.0]])
    np.testing.assert_allclose(pc.decode(probs, k=3).numpy(), [[1 / 3, 1 / 3]], atol=1e-6)
    hd = HeadDirectionCells(2, 1.0, seed=0)
    hd.directions.copy_(torch.tensor([3.0, -3.0]))
    # The circular mean of +3 and -3 rad with equal weights is pi, not 0.
    assert abs(abs(hd.decode(torch.tensor([0.5, 0.5])).item()) - math.pi) < 1e-5


@pytest.mark.parametrize("kwargs", [dict(targets="gauss"), dict(sigma_m=0.0), dict(n_cells=0)])
def test_bad_place_config_raises(kwargs):
    args = dict(n_cells=4, sigma_m=0.1, extent=EXTENT, seed=0) | kwargs
    with pytest.raises(ConfigError, match="expected"):
        PlaceCells(**args)


def test_seed_none_rejected_and_seed_zero_works():
    with pytest.raises(ConfigError, match="seed"):
        HeadDirectionCells(12, 20.0, seed=None)
    assert HeadDirectionCells(12, 20.0, seed=0).seed == 0


def test_dos_narrower_than_the_centre_spacing_is_refused_not_nan():
    # 256 cells in a 6.4 m square are 0.4 m apart; at sigma 0.029 m (the fast preset's Gaussian width) centre and
    # surround softmaxes are both the nearest cell in float32, so the DoS target would be 0/0.
    square = [[-3.2, 3.2], [-3.2, 3.2]]
    raw = PlaceCells(256, 0.029, square, seed=0)  # the same width as a plain softmax is fine
    assert torch.isfinite(raw.code(torch.zeros(1, 2))).all()
    with pytest.raises(ConfigError, match="too narrow for 256 cells in a 6.4 m arena"):
        PlaceCells(256, 0.029, square, seed=0, targets="dos")
    # finite but degenerate: the centre-surround difference holds ~1e-8 of the mass, renormalised rounding noise
    with pytest.raises(ConfigError, match="too narrow"):
        PlaceCells(256, 0.07, square, seed=0, targets="dos")
    ok = PlaceCells(512, 0.35, square, seed=0, targets="dos")  # the dos preset's width scaled to 6.4 m
    code = ok.code(torch.rand(50, 2) * 6.4 - 3.2)
    assert torch.isfinite(code).all() and torch.allclose(code.sum(-1), torch.ones(50), atol=1e-5)


def _script(name):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "scripts" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_target_information_against_hand_values():
    learnable_nats = _script("target_information").learnable_nats
    square = [[-2.0, 2.0], [-2.0, 2.0]]
    x = torch.rand(40000, 2, generator=torch.Generator().manual_seed(0)) * 4 - 2
    # two cells at (±1, 0): one-hot targets split the square in halves, so 1 bit = ln 2 nats is learnable
    pc = PlaceCells(2, 0.1, square, seed=0, targets="onehot")
    pc.centres.copy_(torch.tensor([[-1.0, 0.0], [1.0, 0.0]]))
    hm, ht, mi = learnable_nats(pc, x)
    assert ht == 0 and hm == pytest.approx(math.log(2), abs=1e-3) and mi == pytest.approx(math.log(2), abs=1e-3)
    # fields far wider than the arena make every target the same: nothing to learn
    wide = PlaceCells(16, 100.0, square, seed=0)
    assert learnable_nats(wide, x)[2] == pytest.approx(0.0, abs=1e-6)
