"""The Gymnasium env and the dataset recorder are twins: under the same actions they record the same trajectory.

Both drive a backend of :mod:`trajgen.backends` through :class:`trajgen.odometry.LatencyQueue`, measure the
step velocities with :func:`trajgen.odometry.step_velocities` and add odometry noise with
:func:`trajgen.odometry.noisy_velocities`; these tests hold them to it.
"""

import numpy as np
import pytest

from trajgen.backends import make_backend
from trajgen.config import EnvConfig, NoiseConfig, action_to_cmd_ang
from trajgen.env import HuskySquareEnv
from trajgen.odometry import Odometry, dead_reckon, noisy_velocities, step_velocities
from trajgen.recorder import EpisodeDraws, draw_start, record_stepwise

from .conftest import wrap

ACTIONS = np.array([3, 0, 6, 6, 1, 2, 5, 4, 3, 3, 0, 0, 6, 2, 4] * 2, dtype=np.int8)
SEED = 11


def _env_rollout(env):
    obs, _ = env.reset(seed=SEED)
    frames, cmd, applied = [obs], [], []
    for a in ACTIONS:
        obs, _, _, _, info = env.step(int(a))
        frames.append(obs)
        cmd.append(info["cmd_ang"])
        applied.append(info["applied_cmd_ang"])
    out = {k: np.stack([f[k] for f in frames]) for k in frames[0]}
    out["cmd_ang"] = np.array(cmd, dtype=np.float32)
    out["applied_cmd_ang"] = np.array(applied, dtype=np.float32)
    return out


def _the_given_actions(pos, hd, proposal, queued):
    """A policy that takes the proposals as they are: the recorder then drives exactly ``ACTIONS``."""
    return proposal


@pytest.mark.parametrize("backend, latency", [("kinematic", 2), ("physics", 1), ("physics", 0)])
def test_env_rollout_and_recorder_give_the_same_arrays(backend, latency):
    """Ground-truth positions, headings, velocities and the chosen and applied commands agree bit for bit, and so
    do the noisy forward speed and yaw rate; the dead-reckoned odometry pose agrees to float32 rounding.

    The random streams agree without changing a byte of either: the env draws its start pose and then two
    standard normals per step from ``np_random`` (seeded like ``numpy.random.default_rng(seed)``), so the
    recorder is given the start pose and a (1, T, 2) block of normals drawn in that order from the same seed.
    The dead-reckoned pose cannot be bit-identical: the env integrates it online (a running sum, step by step,
    :class:`~trajgen.odometry.Odometry`) and the recorder from the start pose with ``numpy.cumsum``
    (:func:`~trajgen.odometry.dead_reckon`); the sums are the same recurrence added in a different order, so they
    differ by float64 rounding (~1e-15), and making them agree would change the bytes of either the env's
    observations or the datasets. ``test_online_and_whole_trajectory_odometry_are_one_model`` checks that
    part in float64.
    """
    env = HuskySquareEnv(
        backend=backend, n_steps=len(ACTIONS), config={"noise": {"enabled": True, "latency_steps": latency}}
    )
    got = _env_rollout(env)
    env.close()
    cfg = env.config

    rng = np.random.default_rng(SEED)  # what Env.reset(seed=SEED) seeds np_random with
    start_pos, start_hd = draw_start(rng, 1, cfg)
    noise = rng.standard_normal((1, len(ACTIONS), 2))  # the env's per-step draws, in the same order
    draws = EpisodeDraws(start_pos, start_hd, ACTIONS[None], noise)
    be = make_backend(cfg)
    want = {k: v[0] for k, v in record_stepwise(be, draws, cfg, policy=_the_given_actions).items()}
    be.close()

    np.testing.assert_array_equal(want["action"], ACTIONS)
    same = {  # env observation or info -> recorder field, the env's first frame being the start pose
        "position": np.concatenate([want["init_pos"][None], want["target_pos"]]),
        "heading": np.concatenate([[want["init_hd"]], want["target_hd"]])[:, None],
        "lin_vel": np.concatenate([[0.0], want["lin_vel"]]).astype(np.float32)[:, None],
        "yaw_rate": np.concatenate([[0.0], want["ang_vel"]]).astype(np.float32)[:, None],
        "odom_lin_vel": np.concatenate([[0.0], want["odom_lin_vel"]]).astype(np.float32)[:, None],
        "odom_yaw_rate": np.concatenate([[0.0], want["odom_ang_vel"]]).astype(np.float32)[:, None],
        "cmd_ang": want["cmd_ang"],
    }
    if latency:
        same["applied_cmd_ang"] = want["applied_cmd_ang"]
    else:
        np.testing.assert_array_equal(got["applied_cmd_ang"], want["cmd_ang"])
    for key, w in same.items():
        assert got[key].dtype == w.dtype, key
        np.testing.assert_array_equal(got[key], w, err_msg=key)
    odom_pos = np.concatenate([want["init_pos"][None], want["odom_pos"]])
    odom_hd = np.concatenate([[want["init_hd"]], want["odom_hd"]])[:, None]
    np.testing.assert_allclose(got["odom_position"], odom_pos, rtol=0, atol=1e-6)
    np.testing.assert_allclose(wrap(got["odom_heading"].astype(np.float64) - odom_hd), 0.0, atol=1e-6)
    # the same noise was applied: the noisy velocities differ from the true ones by the same amounts
    assert not np.array_equal(got["odom_lin_vel"], got["lin_vel"])


def test_online_and_whole_trajectory_odometry_are_one_model():
    """Given the same true velocities and noise draws, the env's online :class:`Odometry` and the recorder's
    :func:`dead_reckon` report the same noisy velocities bit for bit and the same poses to float64 rounding."""
    cfg = EnvConfig(backend="kinematic", noise=NoiseConfig(enabled=True))
    rng = np.random.default_rng(3)
    be = make_backend(cfg, 1)
    T = 40
    pos, hd = np.zeros((1, T + 1, 2)), np.zeros((1, T + 1))
    be.reset(np.array([[0.3, -0.2]]), np.array([1.0]))
    pos[:, 0], hd[:, 0] = be.poses()
    for t, a in enumerate(rng.integers(0, 7, T)):
        be.step(cfg.robot.forward_speed_mps, np.array([action_to_cmd_ang(a)]))
        pos[:, t + 1], hd[:, t + 1] = be.poses()
    lin_vel, ang_vel = step_velocities(pos, hd, cfg.dt_s)
    z = rng.standard_normal((1, T, 2))

    v, w = noisy_velocities(lin_vel, ang_vel, z[..., 0], z[..., 1], cfg.noise)
    batch_pos, batch_hd = dead_reckon(pos[:, 0], hd[:, 0], v, w, cfg.dt_s)

    online = Odometry(pos[0, 0], float(hd[0, 0]), cfg.noise, cfg.dt_s)
    reported, online_pos, online_hd = [], [], []
    for t in range(T):
        reported.append(online.step(float(lin_vel[0, t]), float(ang_vel[0, t]), z[0, t, 0], z[0, t, 1]))
        online_pos.append(online.pos)
        online_hd.append(online.hd)
    np.testing.assert_array_equal(np.array(reported), np.stack([v[0], w[0]], axis=-1))
    np.testing.assert_allclose(np.array(online_pos), batch_pos[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.array(online_hd), batch_hd[0], rtol=0, atol=1e-12)
    assert np.abs(batch_pos[0] - pos[0, 1:]).max() > 1e-3  # the noise moved the estimate off the ground truth
