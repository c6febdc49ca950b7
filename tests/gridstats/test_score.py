import json

import numpy as np
import pytest

import gridstats as gs


def make_population(synth, rng, T=120_000):
    pos, hd = synth.random_walk(T, rng)
    X, Y = pos[:, 0], pos[:, 1]
    units = []
    for s, o in zip(np.linspace(1.0, 2.6, 12), np.linspace(0, 55, 12), strict=True):
        units.append(np.maximum(synth.hex_grid(X, Y, s, o, rng.uniform(-1, 1, 2)), 0))
    for k in range(8):
        wall = [X + 3.2, 3.2 - X, Y + 3.2, 3.2 - Y][k % 4]
        units.append(np.exp(-wall / 0.3))
    for k in range(8):
        units.append(np.exp(3.0 * np.cos(hd - k * np.pi / 4)))
    for _ in range(8):
        units.append(rng.uniform(0, 1, T))
    act = np.stack(units, axis=1) + 0.2 * rng.standard_normal((T, len(units)))
    truth = ["grid"] * 12 + ["border"] * 8 + ["head-direction"] * 8 + ["none"] * 8
    return pos, hd, act.astype(np.float32), truth


def test_synthetic_population_is_classified(synth, rng):
    pos, hd, act, truth = make_population(synth, rng)
    t = gs.score(pos, hd, act, extent=synth.EXTENT)
    assert t.num_rows == act.shape[1]
    assert t.column("class").to_pylist() == truth
    spacing = np.asarray(t["spacing"])[:12]
    np.testing.assert_allclose(spacing, np.linspace(1.0, 2.6, 12), atol=0.2)


def test_metadata_records_config_thresholds_and_versions(synth, rng):
    pos, hd = synth.random_walk(5000, rng)
    t = gs.score(pos, None, rng.standard_normal((5000, 3)), bins=16, source={"file": "x.npz"})
    meta = json.loads(t.schema.metadata[b"gridstats"])
    assert meta["config"]["bins"] == [16, 16] and meta["config"]["n_units"] == 3
    assert meta["thresholds"]["grid_score"] == gs.Thresholds().grid_score
    assert set(meta["versions"]) == {"gridstats", "numpy", "scipy", "pyarrow"}
    assert meta["source"] == {"file": "x.npz"}
    assert np.isnan(np.asarray(t["mvl"])).all()  # no headings, no HD scores


# Largest share of noise maps classified border. Before fields over half the arena were ignored, white
# noise smoothed by 1 bin gave ~40 % (one "field" over the whole map: C_M = 1, d_m ~ 1/3, b ~ 0.5).
BORDER_FALSE_POSITIVES = {"white": 0.01, "white_sigma1": 0.02, "smooth1": 0.03, "smooth2": 0.08}


@pytest.mark.parametrize("kind", ["white", "white_sigma1", "smooth1", "smooth2"])
def test_noise_maps_are_rarely_classified_as_grid_or_border(synth, rng, kind):
    # 40 samples per bin on average at 32 x 32 bins.
    T, U = 40_000, 600
    pos, hd = synth.random_walk(T, rng)
    act = rng.standard_normal((T, U), dtype=np.float32)
    if kind.startswith("smooth"):
        # Smooth random maps (sigma 1 or 2 bins at 32 bins) under the sample noise.
        sigma = {"smooth1": 4.0, "smooth2": 8.0}[kind]
        act = synth.sample(synth.smooth_field(rng, U, sigma=sigma), pos).astype(np.float32) + 0.5 * act
    t = gs.score(pos, hd, act, extent=synth.EXTENT, sigma=1.0 if kind == "white_sigma1" else 0.0)
    s60 = np.asarray(t["score_60"])
    rate = np.mean(np.asarray(t["is_grid"]))
    assert rate < 0.01
    assert np.mean(np.asarray(t["is_border"])) < BORDER_FALSE_POSITIVES[kind]
    if kind.startswith("smooth"):
        # gridness alone would be fooled: the extra criteria do the work
        assert np.mean(s60 >= gs.Thresholds().grid_score) > 0.05


def test_null_thresholds_raise_the_bar(synth, rng):
    pos, hd, act, truth = make_population(synth, rng, T=60_000)
    t = gs.score(pos, hd, act, extent=synth.EXTENT)
    null = gs.null_thresholds(t)
    assert null["score_60"][95] == pytest.approx(np.nanpercentile(np.asarray(t["score_60"]), 95))
    t2 = gs.score(pos, hd, act, extent=synth.EXTENT, null=null)
    bar = np.asarray(t2["grid_threshold"])
    assert (bar == max(gs.Thresholds().grid_score, null["score_60"][95])).all()
    assert np.asarray(t2["is_grid"]).sum() < np.asarray(t["is_grid"]).sum()


def test_shuffle_thresholds_are_seeded_and_separate_grids_from_noise(synth, rng):
    pos, hd, act, truth = make_population(synth, rng, T=40_000)
    sub = act[:, [0, 5, 12, 20, 28, 30]]
    a = gs.shuffle_thresholds(pos, hd, sub, n_shuffles=8, seed=3, extent=synth.EXTENT)
    b = gs.shuffle_thresholds(pos, hd, sub, n_shuffles=8, seed=3, extent=synth.EXTENT)
    np.testing.assert_array_equal(a["shifts"], b["shifts"])
    assert a["seed"] == 3 and (a["shifts"] >= a["min_shift"]).all()
    np.testing.assert_array_equal(a["per_unit"]["score_60"][95], b["per_unit"]["score_60"][95])
    t = gs.score(pos, hd, sub, extent=synth.EXTENT, shuffle=a)
    s60 = np.asarray(t["score_60"])
    p95 = np.asarray(t["score_60_p95"])
    assert (s60[:2] > p95[:2]).all()  # grid units beat their own shuffles
    mvl, mvl95 = np.asarray(t["mvl"]), np.asarray(t["mvl_p95"])
    assert mvl[3] > mvl95[3]  # the head-direction unit too
    assert json.loads(t.schema.metadata[b"gridstats"])["shuffle"]["seed"] == 3


@pytest.mark.parametrize("sigma, nan_mode, min_max", [(2.0, "exclude", False), (1.0, "zero", True)])
def test_untuned_units_beat_their_own_shuffles_about_5_percent_of_the_time(synth, rng, sigma, nan_mode, min_max):
    # Temporally smooth but spatially untuned units: the real lag is just one more lag, so a unit exceeds
    # the 95th percentile of 40 shuffles (interpolated between the 38th and 39th of 40) when it ranks in
    # the top 3 of 41, with probability 3/41 = 7.3 %. Units are independent, so over 400 units the share
    # is 7.3 % +- 1.3 %; 12 % is 3.6 standard deviations away. Before the shuffles used score()'s settings,
    # sigma = 2 gave 10 % (score_60), 22 % (border) and 58 % (spatial_info) on 60 units.
    from scipy.ndimage import gaussian_filter1d

    T, U = 30_000, 400
    pos, _ = synth.random_walk(T, rng)
    act = gaussian_filter1d(rng.standard_normal((T, U)), 20, axis=0)
    kw = dict(bins=16, extent=synth.EXTENT, sigma=sigma, nan_mode=nan_mode, min_max=min_max)
    sh = gs.shuffle_thresholds(pos, None, act, n_shuffles=40, seed=1, **kw)
    assert sh["settings"]["sigma"] == sigma and sh["settings"]["nan_mode"] == nan_mode
    t = gs.score(pos, None, act, shuffle=sh, **kw)
    shares = {}
    for k in ("score_60", "score_90", "spatial_info"):
        s, bar = np.asarray(t[k]), np.asarray(t[k + "_p95"])
        assert np.isfinite(s).all() and np.isfinite(bar).all()
        shares[k] = np.mean(s > bar)
    assert all(v < 0.12 for v in shares.values()), shares
    assert np.mean(list(shares.values())) > 0.01, shares  # the test can fail: scores do exceed the bar
    b, bb = np.asarray(t["border"]), np.asarray(t["border_p95"])
    assert np.mean(b > bb) < 0.12


def test_shuffles_with_other_settings_are_refused(synth, rng):
    pos, _ = synth.random_walk(4000, rng)
    act = rng.standard_normal((4000, 2))
    sh = gs.shuffle_thresholds(pos, None, act, n_shuffles=2, bins=8, extent=synth.EXTENT)
    with pytest.raises(gs.GridstatsInputError, match="sigma 0.0 .shuffles. vs 2.0"):
        gs.score(pos, None, act, bins=8, extent=synth.EXTENT, sigma=2.0, shuffle=sh)
    with pytest.raises(gs.GridstatsInputError, match="nan_mode"):
        gs.score(pos, None, act, bins=8, extent=synth.EXTENT, nan_mode="zero", shuffle=sh)
    meta = json.loads(gs.score(pos, None, act, bins=8, extent=synth.EXTENT, shuffle=sh).schema.metadata[b"gridstats"])
    assert meta["shuffle"]["settings"]["sigma"] == 0.0 and meta["shuffle"]["settings"]["bins"] == [8, 8]


def test_shuffles_of_non_square_maps_keep_the_other_scores(synth, rng):
    pos, _ = synth.random_walk(6000, rng)
    act = np.exp(-(pos[:, :1] + 3.2) / 0.5) + 0.05 * rng.standard_normal((6000, 1))
    sh = gs.shuffle_thresholds(pos, None, act, n_shuffles=4, bins=(12, 16), extent=synth.EXTENT)
    assert np.isnan(sh["per_unit"]["score_60"][95]).all()
    assert np.isfinite(sh["per_unit"]["spatial_info"][95]).all()
    with pytest.warns(gs.GridstatsWarning, match="not square"):
        t = gs.score(pos, None, act, bins=(12, 16), extent=synth.EXTENT, shuffle=sh)
    assert np.asarray(t["spatial_info"])[0] > np.asarray(t["spatial_info_p95"])[0]  # a wall cell beats its shuffles
