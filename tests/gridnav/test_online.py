"""The network online equals the offline forward pass over the same recorded velocities, to float32 rounding."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from gridnav import DEFAULT_ENV, GridnavError, OnlineNetwork, ego_velocity, load_step_function
from slgcm.outputs.export import run_network
from slgcm.training.build import load_checkpoint

# one worker trains the fixture network (conftest) and runs every test that needs it
pytestmark = pytest.mark.xdist_group("gridnav")

DT = 0.1  # the fixtures' step (s): conftest.DT


def _wrapped(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def _online(net, init_pos, init_hd, ego_vel):
    net.reset(init_pos, float(init_hd))
    est = [net.step(v) for v in ego_vel]
    return (np.stack([e.g for e in est]), np.stack([e.position for e in est]), np.array([e.heading for e in est]))


def _assert_equal_to_offline(online, offline, i):
    g, pos, hd = online
    np.testing.assert_allclose(g, offline["activations"][i], rtol=0, atol=1e-6)
    np.testing.assert_allclose(pos, offline["decoded_positions"][i], rtol=0, atol=1e-6)
    np.testing.assert_allclose(_wrapped(hd - offline["decoded_headings"][i]), 0.0, atol=1e-5)


def test_the_header_carries_the_cells_and_the_step(step_file, checkpoint):
    loaded = load_checkpoint(checkpoint)
    extra = {"meta.json": ""}
    torch.jit.load(str(step_file), _extra_files=extra)
    header = json.loads(extra["meta.json"])
    assert header["format"] == "slgcm-step-function" and header["version"] == 1
    _, meta = load_step_function(step_file)
    assert meta.dt_s == pytest.approx(DT) and meta.velocity_input == "egocentric" and meta.input_size == 3
    assert meta.seed == 7 and meta.global_step == 20
    assert (meta.hidden_size, meta.bottleneck_size) == (16, 32)
    np.testing.assert_array_equal(meta.place_cell_centres, loaded.place.centres.double().numpy())
    np.testing.assert_array_equal(meta.hd_directions, loaded.hd.directions.double().numpy())
    np.testing.assert_array_equal(meta.extent, [[-1.0, 1.0], [-1.0, 1.0]])
    assert meta.geometry["shape"] == "rectangle"  # the training arena's free area (datasets/FORMAT.md geometry)
    assert meta.geometry["boundary_m"] == [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]


def test_online_steps_equal_the_offline_forward_pass(step_file, checkpoint, slgcm_fixtures):
    loaded = load_checkpoint(checkpoint)
    block = slgcm_fixtures.make_trajectories(3, 60, 2.0, DT, np.random.default_rng(11))
    offline = run_network(loaded.net, loaded.place, loaded.hd, block, loaded.decode_k)
    net = OnlineNetwork(step_file)
    for i in range(3):
        _assert_equal_to_offline(_online(net, block["init_pos"][i], block["init_hd"][i], block["ego_vel"][i]),
                                 offline, i)
        assert net.steps == 60
    # the decoded positions move: the check is not of a constant
    assert np.ptp(offline["decoded_positions"][..., 0]) > 0.1


def test_online_in_the_environment_equals_offline(step_file, checkpoint, rollout):
    """Driven in trajgen/HuskySquare-v0 (by its id), step by step on the robot's own velocity."""
    ego = np.stack([ego_velocity(v, w, DT) for v, w in zip(rollout["lin_vel"], rollout["yaw_rate"], strict=True)])
    net = OnlineNetwork(step_file)
    online = _online(net, rollout["init_pos"], rollout["init_hd"], ego)
    loaded = load_checkpoint(checkpoint)
    block = {"init_pos": rollout["init_pos"][None], "init_hd": np.asarray([rollout["init_hd"]]),
             "ego_vel": ego[None], "target_pos": rollout["position"][None], "target_hd": rollout["heading"][None]}
    offline = run_network(loaded.net, loaded.place, loaded.hd, block, loaded.decode_k)
    _assert_equal_to_offline(online, offline, 0)
    assert DEFAULT_ENV == "trajgen:trajgen/HuskySquare-v0"


def test_the_state_carries_across_steps(step_file):
    net = OnlineNetwork(step_file)
    net.reset([0.0, 0.0], 0.0)
    h0, _ = net.state
    v = np.array([0.5, 0.0, 1.0], dtype=np.float32)
    a = net.step(v)
    b = net.step(v)
    assert not np.allclose(net.state[0], h0) and not np.allclose(a.g, b.g)
    net.reset([0.0, 0.0], 0.0)  # a reset starts again from the same state
    np.testing.assert_array_equal(net.state[0], h0)
    np.testing.assert_array_equal(net.step(v).g, a.g)


def test_a_step_before_reset_is_a_typed_error(step_file):
    net = OnlineNetwork(step_file)
    with pytest.raises(GridnavError, match=r"expected reset\(position, heading\) before step"):
        net.step([0.5, 0.0, 1.0])
    net.reset([0.0, 0.0], 0.0)
    with pytest.raises(GridnavError, match="expected an egocentric velocity of 3 values"):
        net.step([0.5, 0.0])
