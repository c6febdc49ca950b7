"""The readout learns a goal vector from a code with a known answer; the confidence intervals against theory."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from gridnav.bundle import lesion_masks
from gridnav.errors import GridnavError
from gridnav.readout import Readout, ReadoutTraining, train_readout
from gridnav.stepfile import StepMeta
from gridnav.summary import bootstrap_mean, summarise, wilson

U = 24


def _meta(units=U, seed=5):
    return StepMeta(version=1, dt_s=0.2, velocity_input="egocentric", input_size=3, hidden_size=8,
                    bottleneck_size=units, place_cell_centres=np.zeros((4, 2)), hd_directions=np.zeros(3),
                    extent=np.array([[-2.0, 2.0], [-2.0, 2.0]]), geometry={}, seed=seed, global_step=1, raw={})


@pytest.fixture(scope="module")
def acts(tmp_path_factory):
    """A 'grid code' with a known map: g = cos and sin of 12 random plane waves of the position (4 m square)."""
    rng = np.random.default_rng(0)
    pos = rng.uniform(-2, 2, (200, 10, 2)).astype(np.float32)
    k = rng.normal(0, 1.5, (U // 2, 2))
    phase = pos @ k.T
    g = np.concatenate([np.cos(phase), np.sin(phase)], -1).astype(np.float32)
    path = tmp_path_factory.mktemp("acts") / "acts.h5"
    with h5py.File(path, "w") as f:
        f["activations"], f["positions"] = g, pos
        f["place_cell_centres"], f["seed"] = np.zeros((4, 2)), 5
    return path


def test_the_readout_learns_the_vector_between_two_codes(acts, tmp_path):
    readout = train_readout(acts, _meta(), ReadoutTraining(steps=600, batch=256, hidden=128, seed=1))
    info = readout.info
    # chance (predicting 0) is the median vector length, about 2.1 m here; the map is smooth, so far below it
    assert info["holdout_median_error_m"] < 0.25 * info["holdout_median_length_m"], info
    # the same code now and at the goal: a vector of about zero; swapped codes: the opposite vector
    with h5py.File(acts) as f:
        g = f["activations"][:4].reshape(-1, U)
    same = readout.vector(g, g)
    assert np.median(np.linalg.norm(same, axis=1)) < 0.3
    ab, ba = readout.vector(g[:20], g[20:]), readout.vector(g[20:], g[:20])
    assert np.median(np.linalg.norm(ab + ba, axis=1)) < 0.5 * np.median(np.linalg.norm(ab, axis=1))
    readout.save(tmp_path / "r.pt")
    again = Readout.load(tmp_path / "r.pt")
    np.testing.assert_array_equal(again.vector(g, g[::-1]), readout.vector(g, g[::-1]))
    assert again.info == info


def test_the_readout_is_the_same_for_the_same_seed(acts):
    a = train_readout(acts, _meta(), ReadoutTraining(steps=20, hidden=16, seed=3))
    b = train_readout(acts, _meta(), ReadoutTraining(steps=20, hidden=16, seed=3))
    g = np.ones((2, U), dtype=np.float32)
    np.testing.assert_array_equal(a.vector(g, -g), b.vector(g, -g))


def test_activations_of_another_network_are_refused(acts):
    with pytest.raises(GridnavError, match="expected activations of the step function's network"):
        train_readout(acts, _meta(units=32), ReadoutTraining(steps=1))
    with pytest.raises(GridnavError, match="seed 9"):
        train_readout(acts, _meta(seed=9), ReadoutTraining(steps=1))


def test_lesion_masks_silence_the_top_quarter_by_gridness(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    score = np.array([0.1, np.nan, 0.9, -0.2, 0.5, 0.3, 1.2, 0.0])
    pq.write_table(pa.table({"unit": np.arange(8)[::-1].copy(), "score_60": score[::-1].copy()}), tmp_path / "s.parquet")
    masks = lesion_masks(tmp_path / "s.parquet", 8, seed=0)
    np.testing.assert_array_equal(np.flatnonzero(masks["lesion_top"] == 0), [2, 6])
    assert (masks["lesion_random"] == 0).sum() == 2
    with pytest.raises(GridnavError, match="expected scores of units 0..15"):
        lesion_masks(tmp_path / "s.parquet", 16)


@pytest.mark.parametrize("k,n,lo,hi", [(0, 10, 0.0, 0.2775), (5, 10, 0.2366, 0.7634), (10, 10, 0.7225, 1.0),
                                       (90, 100, 0.8256, 0.9448)])
def test_wilson_intervals_match_the_tabulated_values(k, n, lo, hi):
    assert wilson(k, n) == pytest.approx((lo, hi), abs=1e-4)


def test_the_bootstrap_interval_of_a_mean_is_about_1_96_standard_errors():
    v = np.random.default_rng(0).normal(3.0, 1.0, 400)
    lo, hi = bootstrap_mean(v, seed=0)
    se = v.std() / np.sqrt(len(v))
    assert lo < v.mean() < hi
    assert (hi - lo) / 2 == pytest.approx(1.96 * se, rel=0.15)
    assert bootstrap_mean(np.full(7, 2.5)) == (2.5, 2.5)
    # resampling within groups: two groups of constants keep their weights, so the mean never moves
    assert bootstrap_mean([1.0] * 5 + [3.0] * 5, ["a"] * 5 + ["b"] * 5) == (2.0, 2.0)


def test_the_summary_pools_networks_per_condition():
    rows = {"probe": ["none"] * 4, "noise_scale": [1.0] * 4, "outbound_m": [5.0] * 4,
            "estimator": ["place"] * 4, "network": ["a", "a", "b", "b"],
            "final_distance_m": [0.2, 0.6, 1.5, 0.4], "success_0_5m": [True, False, False, True],
            "success_1m": [True, True, False, True], "spl": [0.9, 0.5, 0.0, 0.7],
            "angle_error_rad": [0.1, -0.3, 0.2, 0.0], "vector_error_m": [0.1, 0.2, 0.3, 0.4],
            "distance_to_home_m": [0.2, 0.6, 1.5, 0.4]}
    (r,) = summarise(rows)
    assert r["n"] == 4 and r["networks"] == 2
    assert r["final_m"] == pytest.approx(0.675) and r["final_median_m"] == pytest.approx(0.5)
    assert r["success_1m"] == 0.75 and r["success_0_5m"] == 0.5 and r["spl"] == pytest.approx(0.525)
    assert r["success_1m_by_network"] == {"a": 1.0, "b": 0.5}
    assert r["angle_error_deg"] == pytest.approx(np.degrees(0.15))


def test_the_windows_of_one_trajectory_stay_on_one_side_of_the_split(tmp_path):
    from gridnav.readout import load_acts

    path = tmp_path / "w.h5"
    with h5py.File(path, "w") as f:  # 6 windows of 3 trajectories (ids 40, 12, 7), as a windowed export writes them
        f["activations"] = np.zeros((6, 5, U), np.float32)
        f["positions"] = np.zeros((6, 5, 2), np.float32)
        f["traj_id"] = np.array([40, 40, 12, 12, 7, 7])
        f["place_cell_centres"], f["seed"] = np.zeros((4, 2)), 5
    _, _, groups = load_acts(path, _meta(), 10_000)
    np.testing.assert_array_equal(groups, np.repeat([0, 0, 1, 1, 2, 2], 5))
