import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import trajgen  # noqa: F401  (registers the id)
from trajgen.env import HuskySquareEnv

KINDS = [{"backend": "kinematic"}, {}, {"config": {"noise": {"enabled": True, "latency_steps": 1}}}]


@pytest.mark.filterwarnings("ignore:.*needs a display")  # check_env also builds render_mode="human"
@pytest.mark.parametrize("kwargs", KINDS, ids=["kinematic", "physics", "physics-noise"])
def test_check_env_passes(kwargs):
    env = gym.make(trajgen.ENV_ID, **kwargs)
    check_env(env.unwrapped)
    env.close()


def test_registered_id_truncates_after_100_steps():
    env = gym.make(trajgen.ENV_ID, backend="kinematic")
    env.reset(seed=0)
    steps = 0
    truncated = False
    while not truncated:
        _, reward, terminated, truncated, _ = env.step(3)
        steps += 1
        assert reward == 0.0 and not terminated
    assert steps == 100


def _rollout(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        out.append(env.step(int(a))[0])
    return {k: np.stack([o[k] for o in out]) for k in out[0]}


@pytest.mark.parametrize("backend", ["physics", "kinematic"])
def test_same_seed_same_episode_bit_for_bit(backend):
    actions = np.random.default_rng(0).integers(0, 7, 60)
    a = HuskySquareEnv(backend=backend)
    b = HuskySquareEnv(backend=backend)
    first = _rollout(a, 7, actions)
    _rollout(a, 99, actions[::-1])  # a different episode in between must not leak into the next one
    again = _rollout(a, 7, actions)
    fresh = _rollout(b, 7, actions)
    for k in first:
        assert first[k].tobytes() == again[k].tobytes() == fresh[k].tobytes(), k
    other = _rollout(b, 8, actions)
    assert not np.array_equal(other["position"], first["position"])
    a.close()
    b.close()


def test_reset_draws_start_poses_uniformly_in_the_central_square():
    env = HuskySquareEnv(backend="kinematic")
    starts = np.array([env.reset(seed=s)[0]["position"] for s in range(400)])
    assert np.abs(starts).max() <= 1.05
    # uniform on [-1.05, 1.05]: mean 0, std 2.1/sqrt(12) = 0.606
    np.testing.assert_allclose(starts.std(axis=0), 2.1 / np.sqrt(12), rtol=0.1)


def test_driving_into_a_wall_makes_contact_and_stays_inside():
    env = HuskySquareEnv()
    env.reset(seed=0, options={"position": [2.0, 0.0], "heading": 0.0})
    contacts, xs = 0, []
    for _ in range(40):  # 8 s straight at the +x wall from 1.2 m away
        obs, _, _, _, info = env.step(3)
        contacts += info["wall_contacts"]
        xs.append(obs["position"][0])
    half = env.config.arena.half_m
    assert contacts > 0
    # the chassis (half-length 0.50 m) is stopped by the wall: the centre stays ~half a body length away
    assert max(xs) < half - 0.45
    assert max(xs) > half - 0.6
    env.close()


def test_physics_robot_follows_commanded_yaw_rate_in_steady_state():
    env = HuskySquareEnv()
    env.reset(seed=0, options={"position": [0.0, 0.0], "heading": 0.0})
    rates = [env.step(5)[0]["yaw_rate"][0] for _ in range(15)]
    # the PI loop holds 1.5 rad/s within 10 % once the first second of transient is over
    assert abs(np.mean(rates[5:]) - 1.5) < 0.15
    env.close()


def test_rgb_array_render_shows_the_arena():
    for backend in ("physics", "kinematic"):
        env = HuskySquareEnv(backend=backend, render_mode="rgb_array")
        env.reset(seed=0)
        img = env.render()
        assert img.shape == (320, 320, 3) and img.dtype == np.uint8
        assert img.std() > 5  # not a blank frame
        env.close()


def test_invalid_action_is_a_clear_error():
    env = HuskySquareEnv(backend="kinematic")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action: expected an integer in \[0, 6\], got 7"):
        env.step(7)


def test_episode_length_follows_the_config():
    env = gym.make(trajgen.ENV_ID, backend="kinematic", n_steps=7)
    env.reset(seed=0)
    flags = [env.step(3)[3] for _ in range(7)]
    assert flags == [False] * 6 + [True]


def test_bad_options_and_overrides_are_clear_errors():
    env = HuskySquareEnv(backend="kinematic")
    with pytest.raises(ValueError, match=r"options\['position'\]: expected \|x\|, \|y\| < 2.696 m"):
        env.reset(options={"position": [5.0, 0.0]})
    with pytest.raises(trajgen.ConfigError, match="unknown config key 'foo'"):
        HuskySquareEnv(foo=1)


def test_step_before_reset_is_a_clear_error():
    env = HuskySquareEnv(backend="kinematic")
    with pytest.raises(RuntimeError, match=r"call reset\(\) before step\(\)"):
        env.step(3)


@pytest.mark.parametrize("backend", ["kinematic", "physics"])
def test_both_backends_offer_the_backend_protocol(backend):
    from trajgen.backends import Backend, make_backend
    from trajgen.config import EnvConfig

    be = make_backend(EnvConfig(backend=backend))
    assert isinstance(be, Backend)
    be.reset(np.array([[0.5, -0.5]]), np.array([0.3]))
    img = be.render_top_down(64)
    assert img.shape == (64, 64, 3) and img.dtype == np.uint8
    # walls are bodies only in pybullet: the kinematic backend has no contacts to count, and says so
    assert be.wall_contacts() is None if backend == "kinematic" else be.wall_contacts() == 0
    be.close()


def test_the_kinematic_env_reports_no_wall_contacts():
    env = HuskySquareEnv(backend="kinematic")
    env.reset(seed=0, options={"position": [2.0, 0.0], "heading": 0.0})
    steps = [env.step(3) for _ in range(15)]  # into the +x wall, which stops the centre half a body width off it
    assert all("wall_contacts" not in info for *_, info in steps)
    limit = env.config.arena.half_m - env.config.robot.half_width_m
    assert steps[-1][0]["position"][0] == pytest.approx(limit, abs=1e-6)
