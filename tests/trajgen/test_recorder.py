import numpy as np
import pytest

from trajgen.config import EnvConfig, NoiseConfig
from trajgen.kinematic import KinematicHusky
from trajgen.recorder import EpisodeDraws, draw_episodes, record

from .conftest import wrap


def _constant_action(cfg, k, n_steps):
    draws = EpisodeDraws(np.zeros((1, 2)), np.zeros(1), np.full((1, n_steps), k, dtype=np.int8), None)
    return record(KinematicHusky(cfg, 1), draws, cfg)


def test_constant_turn_traces_the_analytic_circle():
    cfg = EnvConfig(backend="kinematic", n_steps=20)
    f = _constant_action(cfg, 6, 20)  # +2.25 rad/s from the origin facing +x
    v, w, dt = cfg.robot.forward_speed_mps, 2.25, cfg.dt_s
    t = dt * np.arange(1, 21)
    expected = np.stack([v / w * np.sin(w * t), v / w * (1 - np.cos(w * t))], axis=1)
    np.testing.assert_allclose(f["target_pos"][0], expected, atol=1e-6)
    np.testing.assert_allclose(f["target_hd"][0], wrap(w * t), atol=1e-6)
    np.testing.assert_allclose(f["ang_vel"][0], 2.25, atol=1e-5)
    # chord speed: 2(v/ω)·sin(ω·dt/2)/dt
    np.testing.assert_allclose(f["lin_vel"][0], 2 * v / w * np.sin(w * dt / 2) / dt, rtol=1e-6)


def test_straight_line_at_commanded_speed():
    cfg = EnvConfig(backend="kinematic", n_steps=10)
    f = _constant_action(cfg, 3, 10)
    np.testing.assert_allclose(f["target_pos"][0, :, 0], 0.5 * 0.2 * np.arange(1, 11), rtol=1e-6)
    np.testing.assert_array_equal(f["ego_vel"][0, :, 1:], np.tile([0.0, 1.0], (10, 1)))


@pytest.mark.parametrize("backend", ["kinematic", "physics"])
def test_field_identities_hold(backend):
    cfg = EnvConfig(backend=backend, n_steps=30)
    n = 50 if backend == "kinematic" else 2
    draws = draw_episodes(np.random.default_rng(0), n, cfg)
    from trajgen.backends import make_backend

    if backend == "kinematic":
        f = record(make_backend(cfg, n), draws, cfg)
    else:
        be = make_backend(cfg)
        parts = [record(be, draws[i : i + 1], cfg) for i in range(n)]
        be.close()
        f = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    pos = np.concatenate([f["init_pos"][:, None], f["target_pos"]], axis=1).astype(np.float64)
    hd = np.concatenate([f["init_hd"][:, None], f["target_hd"]], axis=1).astype(np.float64)
    dt = cfg.dt_s
    np.testing.assert_allclose(f["ang_vel"] * dt, wrap(np.diff(hd, axis=1)), atol=2e-6)
    np.testing.assert_allclose(np.abs(f["lin_vel"]) * dt, np.linalg.norm(np.diff(pos, axis=1), axis=-1), atol=2e-6)
    np.testing.assert_array_equal(f["ego_vel"][..., 0], f["lin_vel"])
    np.testing.assert_allclose(f["ego_vel"][..., 1], np.sin(f["ang_vel"] * dt), atol=1e-6)
    np.testing.assert_allclose(f["ego_vel"][..., 2], np.cos(f["ang_vel"] * dt), atol=1e-6)
    np.testing.assert_array_equal(f["cmd_ang"], -2.25 + 0.75 * f["action"])
    for k in ("init_hd", "target_hd"):
        assert f[k].min() >= -np.float32(np.pi) and f[k].max() < np.float32(np.pi)
    assert {k: v.dtype.name for k, v in f.items()} == {
        "init_pos": "float32", "init_hd": "float32", "target_pos": "float32", "target_hd": "float32",
        "lin_vel": "float32", "ang_vel": "float32", "ego_vel": "float32", "action": "int8", "cmd_ang": "float32",
    }  # fmt: skip
    # starts are uniform in the central 2.1 m square
    assert np.abs(f["init_pos"]).max() <= 1.05 + 1e-6


def test_noise_free_odometry_reproduces_the_ground_truth():
    cfg = EnvConfig(
        backend="kinematic",
        n_steps=50,
        noise=NoiseConfig(enabled=True, lin_vel_rel_std=0, lin_vel_std_mps=0, ang_vel_rel_std=0, ang_vel_std_radps=0),
    )
    f = record(KinematicHusky(cfg, 20), draw_episodes(np.random.default_rng(4), 20, cfg), cfg)
    np.testing.assert_allclose(f["odom_pos"], f["target_pos"], atol=1e-5)
    np.testing.assert_allclose(f["odom_hd"], f["target_hd"], atol=1e-5)
    np.testing.assert_array_equal(f["odom_ego_vel"], f["ego_vel"])
    assert "applied_cmd_ang" not in f  # no latency, nothing delayed


def test_noise_has_the_configured_spread_and_latency_delays_commands():
    noise = NoiseConfig(enabled=True, lin_vel_rel_std=0.1, lin_vel_std_mps=0.0, latency_steps=3)
    cfg = EnvConfig(backend="kinematic", n_steps=40, noise=noise)
    f = record(KinematicHusky(cfg, 400), draw_episodes(np.random.default_rng(5), 400, cfg), cfg)
    rel = (f["odom_lin_vel"] - f["lin_vel"]) / f["lin_vel"]
    assert abs(rel.std() - 0.1) < 0.005 and abs(rel.mean()) < 0.005
    np.testing.assert_array_equal(f["applied_cmd_ang"][:, 3:], f["cmd_ang"][:, :-3])
    np.testing.assert_array_equal(f["applied_cmd_ang"][:, :3], 0.0)
    # the heading follows the applied (delayed) command, not the chosen one
    np.testing.assert_allclose(f["ang_vel"], f["applied_cmd_ang"], atol=1e-4)


@pytest.mark.parametrize("latency", [0, 2])
def test_fused_kinematic_path_agrees_with_the_stepwise_loop(latency):
    from trajgen.recorder import record_kinematic, record_stepwise

    cfg = EnvConfig(backend="kinematic", noise=NoiseConfig(enabled=latency > 0, latency_steps=latency))
    draws = draw_episodes(np.random.default_rng(6), 300, cfg)
    fused = record_kinematic(draws, cfg)
    stepwise = record_stepwise(KinematicHusky(cfg, 300), draws, cfg)
    np.testing.assert_array_equal(fused["action"], stepwise["action"])  # the same decisions, near walls too
    assert (fused["action"] != draws.proposals).any()
    for k in fused:
        np.testing.assert_allclose(fused[k], stepwise[k], atol=1e-5, err_msg=k)  # float32 rounding of ~1e-9 m


@pytest.mark.parametrize("latency", [1, 3])
def test_override_accounts_for_latency(latency):
    cfg = EnvConfig(backend="kinematic", noise=NoiseConfig(latency_steps=latency))
    f = record(KinematicHusky(cfg, 4000), draw_episodes(np.random.default_rng(7), 4000, cfg), cfg)
    at_wall = np.abs(f["target_pos"]).max(axis=-1) >= cfg.arena.half_m - cfg.robot.half_width_m - 1e-6
    # deciding from the current pose instead of the pose after the queued commands pinned 6-11 % of steps
    assert at_wall.mean() < 0.01
