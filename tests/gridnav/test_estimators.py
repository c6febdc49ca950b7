"""Each estimator on a case with a known answer."""

from __future__ import annotations

import numpy as np
import pytest

from gridnav import (
    DeadReckoning,
    GridnavError,
    OnlineNetwork,
    dead_reckon,
    ego_velocity,
    odometry_vector,
    oracle_vector,
    place_vector,
    vector_error,
)

# one worker trains the fixture network (conftest) and runs every test that needs it
pytestmark = pytest.mark.xdist_group("gridnav")

DT = 0.1  # the fixtures' step (s): conftest.DT


def test_the_oracle_has_zero_error(rollout):
    goal = rollout["init_pos"]
    truth = goal - rollout["position"]
    est = oracle_vector(rollout["position"], goal)
    dist, angle, length = vector_error(est, truth)
    assert est.shape == (40, 2)
    np.testing.assert_array_equal(dist, 0.0)
    np.testing.assert_array_equal(angle, 0.0)
    np.testing.assert_array_equal(length, 0.0)


def test_dead_reckoning_without_noise_equals_the_truth(rollout):
    """Both the clean velocities and the zero-noise odometry's, integrated, give the robot's true poses."""
    params = DeadReckoning(DT)
    assert np.ptp(rollout["position"][:, 0]) > 0.5  # it drove somewhere (40 steps at 0.5 m/s... and turned)
    for v, w in (("lin_vel", "yaw_rate"), ("odom_lin_vel", "odom_yaw_rate")):
        pos, hd = dead_reckon(rollout["init_pos"], rollout["init_hd"], rollout[v], rollout[w], params)
        np.testing.assert_allclose(pos, rollout["position"], rtol=0, atol=2e-5)  # float32 observations
        np.testing.assert_allclose((hd - rollout["heading"] + np.pi) % (2 * np.pi) - np.pi, 0.0, atol=2e-5)
    np.testing.assert_allclose(rollout["odom_position"], rollout["position"], rtol=0, atol=1e-5)
    # the goal vector to home from the reckoned poses is then the true one
    goal = rollout["init_pos"]
    dist, _, _ = vector_error(odometry_vector(pos, goal), goal - rollout["position"])
    assert dist.max() < 2e-5


def test_dead_reckoning_of_a_circle():
    """A constant turn: every step is a chord v·dt turned by ω·dt, so the poses lie on the circle through the start
    of radius R = v·dt / (2 sin(ω·dt / 2)), centred R to the left of it."""
    v, w, T, dt = 0.5, 0.75, 50, 0.2
    pos, hd = dead_reckon(np.zeros(2), 0.0, np.full(T, v), np.full(T, w), DeadReckoning(dt))
    t = np.arange(1, T + 1) * w * dt
    np.testing.assert_allclose(hd, (t + np.pi) % (2 * np.pi) - np.pi, atol=1e-12)
    radius = v * dt / (2 * np.sin(w * dt / 2))
    np.testing.assert_allclose(np.linalg.norm(pos - [0.0, radius], axis=-1), radius, rtol=1e-12)
    # and one turn (2π / (ω·dt) steps, here 41.9) brings it back near the start: step 42 is 0.05 m past it
    assert np.linalg.norm(pos[41]) < 0.1


def test_the_place_vector_is_zero_at_the_goal_and_follows_the_decoded_positions(step_file, rollout):
    net = OnlineNetwork(step_file)
    net.reset(rollout["init_pos"], float(rollout["init_hd"]))
    decoded = np.stack([net.step(ego_velocity(v, w, DT)).position
                        for v, w in zip(rollout["lin_vel"], rollout["yaw_rate"], strict=True)])
    at_goal = decoded[10]
    vec = place_vector(decoded, at_goal)
    np.testing.assert_array_equal(vec[10], 0.0)
    np.testing.assert_allclose(vec, at_goal - decoded, rtol=0, atol=0)
    assert np.abs(vec).max() > 0


def test_vector_error_known_values():
    dist, angle, length = vector_error([[0.0, 2.0]], [[1.0, 0.0]])
    np.testing.assert_allclose(dist, [np.sqrt(5.0)])
    np.testing.assert_allclose(angle, [np.pi / 2])
    np.testing.assert_allclose(length, [1.0])


def test_bad_arrays_and_parameters_are_typed_errors():
    with pytest.raises(GridnavError, match=r"expected true_now of shape \(\.\.\., 2\)"):
        oracle_vector([1.0, 2.0, 3.0], [0.0, 0.0])
    with pytest.raises(GridnavError, match="expected dt_s > 0"):
        DeadReckoning(0.0)
    with pytest.raises(GridnavError, match="expected lin_vel and yaw_rate of shape"):
        dead_reckon(np.zeros(2), 0.0, np.zeros(5), np.zeros(4), DeadReckoning(0.1))


def test_the_online_dead_reckoner_equals_the_batch_one():
    from gridnav.estimators import DeadReckoner

    rng = np.random.default_rng(4)
    v, w = rng.uniform(0, 1, 50), rng.uniform(-2, 2, 50)
    pos, hd = dead_reckon([0.3, -0.1], 0.7, v, w, DeadReckoning(0.2))
    online = DeadReckoner([0.3, -0.1], 0.7, DeadReckoning(0.2))
    steps = []
    for a, b in zip(v, w, strict=True):
        online.step(a, b)
        steps.append((online.pos.copy(), online.hd))
    np.testing.assert_allclose(np.array([p for p, _ in steps]), pos, atol=1e-12)
    np.testing.assert_allclose((np.array([h for _, h in steps]) + np.pi) % (2 * np.pi) - np.pi, hd, atol=1e-12)
    twin = online.copy()
    twin.step(1.0, 0.0)
    assert not np.array_equal(twin.pos, online.pos)  # a copy does not share its state
