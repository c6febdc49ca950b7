"""The arena queries against brute force, and the explorer and controller against the environment itself."""

from __future__ import annotations

import numpy as np
import pytest

from gridnav import make_env
from gridnav.arena import Arena
from gridnav.drive import COMMANDS, Exploration, Explorer, check_commands, steer
from gridnav.errors import EnvError, GridnavError

SQUARE = {"boundary_m": [[-3.2, -3.2], [3.2, -3.2], [3.2, 3.2], [-3.2, 3.2]], "holes_m": [], "walls_m": []}
WITH_HOLE = {**SQUARE, "holes_m": [[[1.0, 1.0], [2.0, 1.0], [2.0, 2.0], [1.0, 2.0]]],
             "walls_m": [[[-2.0, -3.2], [-2.0, -1.0]]]}


def test_square_clearance_is_the_distance_to_the_nearest_side():
    arena = Arena.from_geometry(SQUARE)
    p = np.random.default_rng(0).uniform(-4, 4, (2000, 2))
    inside = np.all(np.abs(p) < 3.2, axis=1)
    np.testing.assert_array_equal(arena.inside(p), inside)
    d_in = np.min(3.2 - np.abs(p), axis=1)
    np.testing.assert_allclose(arena.clearance(p)[inside], d_in[inside], atol=1e-12)
    assert np.all(arena.clearance(p)[~inside] < 0)


def test_holes_and_walls_against_a_dense_sampling_of_the_faces():
    arena = Arena.from_geometry(WITH_HOLE)
    assert not arena.inside([1.5, 1.5]) and arena.inside([0.0, 0.0]) and not arena.inside([3.3, 0.0])
    t = np.linspace(0, 1, 4001)[:, None]
    dense = np.concatenate([a + t * (b - a) for a, b in arena.segments])  # every face, 4,001 points each
    p = np.random.default_rng(1).uniform(-3.1, 3.1, (300, 2))
    p = p[arena.inside(p)]
    brute = np.linalg.norm(p[:, None] - dense[None], axis=-1).min(1)
    np.testing.assert_allclose(arena.clearance(p), brute, atol=1e-3)


def test_draw_point_keeps_its_clearance_and_says_when_there_is_no_room():
    arena = Arena.from_geometry(WITH_HOLE)
    rng = np.random.default_rng(2)
    pts = np.array([arena.draw_point(rng, 0.8) for _ in range(50)])
    assert np.all(arena.clearance(pts) >= 0.8)
    with pytest.raises(GridnavError, match="room for a point 4 m from every wall"):
        arena.draw_point(rng, 4.0)


@pytest.mark.parametrize("bearing,heading,dt,action", [
    (0.0, 0.0, 0.2, 3),          # straight ahead
    (np.pi / 2, 0.0, 0.2, 6),    # a quarter turn left: more than one step holds, the fastest left turn
    (-np.pi / 2, 0.0, 0.2, 0),
    (0.15, 0.0, 0.2, 4),         # 0.75 rad/s is the nearest command to 0.15 / 0.2
    (np.pi - 0.1, -np.pi + 0.1, 0.2, 2),  # across the ±π seam: 0.2 rad to the right
])
def test_steer_takes_the_command_nearest_the_wanted_turn(bearing, heading, dt, action):
    assert steer([np.cos(bearing), np.sin(bearing)], heading, dt) == action


def test_the_command_table_is_the_environments():
    env = make_env(config={"backend": "kinematic"})
    try:
        env.reset(seed=0)
        for a in range(7):
            _, _, _, _, info = env.step(a)
            check_commands(a, info)
            assert info["cmd_ang"] == pytest.approx(COMMANDS[a])
    finally:
        env.close()
    with pytest.raises(EnvError, match="expected an environment whose action 2 commands -0.75 rad/s"):
        check_commands(2, {"cmd_ang": 0.0})


def test_the_explorer_keeps_away_from_the_walls():
    env = make_env(config={"backend": "kinematic", "n_steps": 10**6})
    arena = Arena.from_geometry(SQUARE)
    explorer = Explorer(arena, 0.5, 0.2, Exploration(), np.random.default_rng(3))
    try:
        obs, _ = env.reset(seed=1, options={"position": [0.0, 0.0], "heading": 0.0})
        pos, actions = [], []
        for _ in range(3000):
            a = explorer.act(obs["position"].astype(float), float(obs["heading"][0]))
            obs, *_ = env.step(a)
            pos.append(obs["position"].astype(float))
            actions.append(a)
    finally:
        env.close()
    pos = np.array(pos)
    # the margin is kept 6 steps ahead; the robot itself stays well clear and covers the arena
    assert arena.clearance(pos).min() > 0.45
    assert np.ptp(pos[:, 0]) > 4.0 and np.ptp(pos[:, 1]) > 4.0
    assert np.bincount(actions, minlength=7).argmax() == 3
