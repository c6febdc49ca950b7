import numpy as np

from trajgen.config import ArenaConfig, EnvConfig, PolicyConfig
from trajgen.dataset.manifest import occupancy_coverage
from trajgen.kinematic import KinematicHusky
from trajgen.policy import WallAvoidingRandomPolicy
from trajgen.recorder import draw_episodes, make_policy, record


def test_interior_robots_keep_their_uniform_proposals():
    policy = make_policy(EnvConfig())
    rng = np.random.default_rng(0)
    proposals = WallAvoidingRandomPolicy.propose(rng, 70_000, 1)[:, 0]
    out = policy(np.zeros((70_000, 2)), rng.uniform(-np.pi, np.pi, 70_000), proposals)
    assert np.array_equal(out, proposals)
    counts = np.bincount(out, minlength=7)
    # chi-square test of uniformity over the 7 actions at the 0.1% level (6 dof: critical value 22.46)
    chi2 = ((counts - 10_000) ** 2 / 10_000).sum()
    assert set(np.unique(out)) == set(range(7)) and chi2 < 22.46


def test_override_turns_away_from_a_wall_ahead():
    cfg = EnvConfig()
    policy = make_policy(cfg)
    half = cfg.arena.half_m
    # facing the +x wall, 0.55 m from it, slightly rotated to the left: the safest action turns left (k > 3)
    pos = np.array([[half - 0.55, 0.0]])
    out = policy(pos, np.array([0.3]), np.array([3], dtype=np.int8))
    assert out[0] == 6
    out = policy(pos, np.array([-0.3]), np.array([3], dtype=np.int8))
    assert out[0] == 0
    # moving parallel to the wall, the proposal is kept
    out = policy(np.array([[half - 0.8, 0.0]]), np.array([np.pi / 2]), np.array([2], dtype=np.int8))
    assert out[0] == 2


def test_lookahead_offsets_match_stepping_the_kinematic_model():
    cfg = EnvConfig(backend="kinematic")
    policy = make_policy(cfg)
    offsets = policy._offsets(6)
    for k in range(7):
        robot = KinematicHusky(cfg, 1)
        robot.reset(np.zeros((1, 2)), np.zeros(1))
        for j in range(6):
            robot.step(cfg.robot.forward_speed_mps, np.array([-2.25 + 0.75 * k]))
            np.testing.assert_allclose(robot.pos[0], [offsets[k, j].real, offsets[k, j].imag], atol=1e-12)


def test_occupancy_is_near_uniform_and_the_walls_are_not_hit():
    cfg = EnvConfig(backend="kinematic")
    draws = draw_episodes(np.random.default_rng(1), 4000, cfg)
    fields = record(KinematicHusky(cfg, 4000), draws, cfg)
    half = cfg.arena.half_m - cfg.robot.half_width_m
    cov = occupancy_coverage(fields["target_pos"], half_m=half, bins=16, arena_half_m=cfg.arena.half_m)
    # measured on 20k trajectories: CV 0.20 (docs/trajgen.md); without the override the walk pins on the walls
    assert cov["cv"] < 0.26 and cov["min_over_mean"] > 0.3
    # the kinematic model stops the centre half a body width from a wall; few steps end there (measured on 20k
    # trajectories: 0.1 %, in corners the robot entered heading into the corner)
    at_wall = np.abs(fields["target_pos"]).max(axis=-1) >= cfg.arena.half_m - cfg.robot.half_width_m - 1e-6
    assert at_wall.mean() < 3e-3


def test_without_override_coverage_is_much_worse():
    base = EnvConfig(backend="kinematic")
    no_override = EnvConfig(backend="kinematic", policy=PolicyConfig(margin_m=0.0))
    half = base.arena.half_m - base.robot.half_width_m
    cvs = []
    for cfg in (base, no_override):
        fields = record(KinematicHusky(cfg, 3000), draw_episodes(np.random.default_rng(2), 3000, cfg), cfg)
        cvs.append(occupancy_coverage(fields["target_pos"], half_m=half, bins=16, arena_half_m=4)["cv"])
    assert cvs[1] > 2 * cvs[0]


def test_policy_is_vectorised_consistently():
    arena = ArenaConfig()
    policy = WallAvoidingRandomPolicy(PolicyConfig(), arena, speed_mps=0.5, dt_s=0.2)
    rng = np.random.default_rng(3)
    pos = rng.uniform(-3.0, 3.0, (500, 2))
    hd = rng.uniform(-np.pi, np.pi, 500)
    prop = rng.integers(0, 7, 500).astype(np.int8)
    batch = policy(pos, hd, prop)
    one_by_one = [policy(pos[i : i + 1], hd[i : i + 1], prop[i : i + 1])[0] for i in range(500)]
    assert np.array_equal(batch, one_by_one)
    assert (batch != prop).sum() > 0
