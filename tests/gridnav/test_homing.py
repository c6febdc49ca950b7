"""Homing trials with known answers: the oracle arrives, zero-noise odometry is the oracle, the fork is exact."""

from __future__ import annotations

import numpy as np
import pytest

from gridnav import DEFAULT_ENV, OnlineNetwork
from gridnav.arena import Arena
from gridnav.drive import Exploration, Homing
from gridnav.env import homing_envs
from gridnav.homing import Kit, Trial, probe_estimators, run_trial

# one worker trains the fixture network (conftest) and runs every test that needs it
pytestmark = pytest.mark.xdist_group("gridnav")

DT = 0.1  # the fixtures' step (s): conftest.DT
# The 6.4 m square, not the fixture network's 2 m one: there the Husky touches the walls, where dead reckoning is no
# longer exact, and these tests need it exact. The network's estimates are meaningless here; nothing tested needs them.
SQUARE = {"boundary_m": [[-3.2, -3.2], [3.2, -3.2], [3.2, 3.2], [-3.2, 3.2]]}
EXPLORE = Exploration()


@pytest.fixture(scope="module")
def kit(step_file):
    net = OnlineNetwork(step_file)
    return Kit(net, OnlineNetwork(step_file)), Arena.from_geometry(SQUARE)


def _trials(kit, noise_scale, n, probe="none", outbound=3.0, copy_env=True, homing=None, steer_heading="auto"):
    (k, arena) = kit
    settings, env, home_env = homing_envs(DEFAULT_ENV, {"backend": "kinematic", "dt_s": DT}, noise_scale)
    try:
        out = [run_trial(Trial(i, 11, outbound, probe, probe_estimators(probe), settings.speed_mps, DT, EXPLORE,
                               homing or Homing(), copy_env=copy_env, steer_heading=steer_heading), k, arena, env, home_env)
               for i in range(n)]
    finally:
        env.close()
        home_env.close()
    return [r for rows, _ in out for r in rows], [p for _, p in out]


def _by(rows, name):
    return [r for r in rows if r["estimator"] == name]


def test_the_oracle_arrives_and_zero_noise_odometry_drives_its_path(kit):
    rows, paths = _trials(kit, 0.0, 4)
    oracle, odometry = _by(rows, "oracle"), _by(rows, "odometry")
    assert len(oracle) == 4 and all(r["arrived"] for r in oracle)
    for r in oracle:
        assert r["vector_error_m"] == 0.0 and r["angle_error_rad"] == 0.0 and r["length_error_m"] == 0.0
        # it stops at the first step inside the arrival radius: within it, and at most one step beyond it before
        assert r["final_distance_m"] < 0.3 and r["success_0_5m"] and r["success_1m"]
        assert r["true_vector_m"] == pytest.approx(np.hypot(r["goal_x"] - r["start_x"], r["goal_y"] - r["start_y"]))
        assert 0 < r["spl"] <= 1 and r["spl"] == pytest.approx(r["true_vector_m"] / max(r["homing_path_m"],
                                                                                        r["true_vector_m"]))
    for o, d, p in zip(oracle, odometry, paths, strict=True):
        # float32 observations: dead reckoning is exact to ~1e-5 m, so it steers as the oracle does
        assert d["vector_error_m"] < 1e-3 and d["final_distance_m"] == pytest.approx(o["final_distance_m"], abs=1e-3)
        np.testing.assert_allclose(p["odometry"], p["oracle"], atol=1e-3)
        assert len(p["outbound"]) == int(np.ceil(3.0 / (0.5 * DT))) + 2  # the start, the home step, 3 m of path
    # every estimator starts its return from the same outbound end
    for p in paths:
        starts = {tuple(np.round(v[0], 9)) for k, v in p.items() if k != "outbound"}
        assert starts == {tuple(np.round(p["outbound"][-1], 9))}


def test_a_copied_environment_and_a_replayed_one_give_the_same_trials(kit):
    copied, _ = _trials(kit, 1.0, 2, copy_env=True)
    replayed, _ = _trials(kit, 1.0, 2, copy_env=False)
    assert copied == replayed
    again, _ = _trials(kit, 1.0, 2, copy_env=True)
    assert again == copied
    assert copied[0]["home_x"] != _by(copied, "oracle")[1]["home_x"]  # trials differ from each other


def test_success_and_spl_follow_the_final_distance(kit):
    rows, _ = _trials(kit, 3.0, 3, homing=Homing(max_steps=40))
    for r in rows:
        assert r["success_1m"] == (r["final_distance_m"] <= 1.0)
        assert r["success_0_5m"] == (r["final_distance_m"] <= 0.5)
        assert (r["spl"] == 0) or r["success_1m"]
        assert r["homing_steps"] <= 40 and (r["arrived"] or r["homing_steps"] == 40)
    assert {r["estimator"] for r in rows} == {"oracle", "odometry", "place", "untrained"}  # no readout in the kit


def test_the_fake_goal_and_lesions(kit):
    (k, arena) = kit
    rows, _ = _trials(kit, 0.0, 2, probe="fake_goal")
    for r in _by(rows, "oracle"):
        assert (r["goal_x"], r["goal_y"]) != (r["home_x"], r["home_y"])
        assert r["final_distance_m"] < 0.3 and r["distance_to_home_m"] > 0.0  # it drives to the fake goal
    units = k.net.meta.bottleneck_size
    k.masks["lesion_top"] = np.ones(units, dtype=np.float32)  # silencing nothing changes nothing
    k.masks["lesion_random"] = np.zeros(units, dtype=np.float32)
    try:
        intact, _ = _trials(kit, 0.0, 2)
        spared, _ = _trials(kit, 0.0, 2, probe="lesion_top")
        silenced, _ = _trials(kit, 0.0, 2, probe="lesion_random")
    finally:
        k.masks.clear()
    keys = ("final_distance_m", "vector_error_m", "homing_steps")
    assert [{c: r[c] for c in keys} for r in _by(spared, "place")] == \
        [{c: r[c] for c in keys} for r in _by(intact, "place")]
    assert [r["vector_error_m"] for r in _by(silenced, "place")] != [r["vector_error_m"] for r in _by(intact, "place")]


def test_the_network_estimators_may_steer_by_the_odometry_heading(kit):
    from gridnav.errors import GridnavError
    from gridnav.homing import steering_by_odometry

    assert not steering_by_odometry("auto", "egocentric") and steering_by_odometry("auto", "allocentric")
    assert steering_by_odometry("odometry", "egocentric") and not steering_by_odometry("network", "allocentric")
    with pytest.raises(GridnavError, match="expected a steering heading among auto, network, odometry"):
        steering_by_odometry("compass", "egocentric")
    network, _ = _trials(kit, 1.0, 2, steer_heading="network")
    odometry, _ = _trials(kit, 1.0, 2, steer_heading="odometry")
    for name in ("oracle", "odometry"):  # they steer by their own heading either way
        assert _by(network, name) == _by(odometry, name)
    # the goal vector at the start of homing is the network's either way; the path it then drives is not
    assert [r["vector_error_m"] for r in _by(network, "place")] == [r["vector_error_m"] for r in _by(odometry, "place")]
    assert [r["homing_path_m"] for r in _by(network, "place")] != [r["homing_path_m"] for r in _by(odometry, "place")]
