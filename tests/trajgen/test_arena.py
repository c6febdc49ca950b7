"""Arenas beyond the square: the geometry against analytic values and brute force, containment and coverage of
many trajectories, the pybullet bodies against the polygons, and every bad arena as a clear error."""

import dataclasses
import math

import numpy as np
import pytest

from trajgen import ARENAS
from trajgen.arena import ArenaGeometry, inside, is_simple, polygons_of, signed_area
from trajgen.config import ArenaConfig, EnvConfig, GenerationConfig, from_dict
from trajgen.errors import ConfigError
from trajgen.recorder import draw_episodes, record, record_kinematic

L_SHAPE = {"shape": "polygon", "vertices": [[-3, -3], [3, -3], [3, 3], [0, 3], [0, 0], [-3, 0]],
           "walls": [{"start": [1.5, -3.0], "end": [1.5, -1.0], "thickness_m": 0.1}]}
#: One arena of every kind: the registered ones and a concave polygon with an inner wall built against its side.
KINDS = {"square": {}, "rectangle": ARENAS["trajgen/HuskyRectangle-v0"], "circle": ARENAS["trajgen/HuskyCircle-v0"],
         "obstacles": ARENAS["trajgen/HuskyObstacles-v0"], "polygon": L_SHAPE}


def env(arena, **kw) -> EnvConfig:
    return from_dict(EnvConfig, {"arena": arena, **kw})


def z_of(p):
    p = np.asarray(p, dtype=np.float64).reshape(-1, 2)
    return p[:, 0] + 1j * p[:, 1]


# --- the geometry ---------------------------------------------------------------------------------------------


def test_square_polygon_and_its_clearance_are_the_analytic_ones():
    g = ArenaGeometry.of(env({"shape": "rectangle", "width_m": 4.0, "height_m": 2.0}))
    assert g.extent == ((-2.0, 2.0), (-1.0, 1.0)) and signed_area(g.boundary) == pytest.approx(8.0)
    p = np.random.default_rng(0).uniform([-2.5, -1.5], [2.5, 1.5], size=(5000, 2))
    analytic = np.minimum(2.0 - np.abs(p[:, 0]), 1.0 - np.abs(p[:, 1]))  # exact inside; its sign is exact outside
    got = g.clearance(z_of(p))
    inner = analytic > 0
    np.testing.assert_allclose(got[inner], analytic[inner], atol=1e-12)
    assert np.array_equal(got > 0, analytic > 0)


def test_circle_is_the_64_gon_around_the_circle():
    d = 7.2219
    g = ArenaGeometry.of(env({"shape": "circle", "side_m": d}))
    r = d / 2
    assert len(g.boundary) == 64 and np.allclose(g.extent, [[-r, r], [-r, r]], atol=1e-12)
    assert np.abs(g.boundary).min() == pytest.approx(r / math.cos(math.pi / 64))
    # the sides touch the circle: inside it the clearance lies between r − |p| and that plus the sagitta
    p = np.random.default_rng(1).uniform(-r, r, size=(20000, 2))
    p = p[np.hypot(*p.T) < r]
    gap = g.clearance(z_of(p)) - (r - np.hypot(*p.T))
    assert gap.min() > -1e-12 and gap.max() < r * (1 / math.cos(math.pi / 64) - 1) + 1e-12
    assert signed_area(g.boundary) == pytest.approx(64 * r * r * math.tan(math.pi / 64))
    assert len(g.walls) == 4  # four quarter-arcs from axis point to axis point
    for q, wall in enumerate(g.walls):
        assert wall[0] == pytest.approx(r * np.exp(0.5j * math.pi * q)) and len(wall) == 18


def test_point_in_polygon_against_brute_force_on_a_concave_polygon():
    boundary, holes, walls = polygons_of(from_dict(ArenaConfig, L_SHAPE))
    p = np.random.default_rng(2).uniform(-3.2, 3.2, size=(20000, 2))
    brute = (np.abs(p[:, 0]) < 3) & (np.abs(p[:, 1]) < 3) & ~((p[:, 0] < 0) & (p[:, 1] > 0))
    assert np.array_equal(inside(boundary, z_of(p)), brute)
    in_wall = (np.abs(p[:, 0] - 1.5) < 0.05) & (p[:, 1] < -1.0) & (p[:, 1] > -3.0)
    assert np.array_equal(inside(holes[0], z_of(p)), in_wall)
    assert len(walls) == 6 + 1 and np.array_equal(walls[-1][0], walls[-1][-1])  # 6 sides, and the wall's outline


def test_the_two_clearance_paths_agree_on_convex_arenas():
    """The half-plane shortcut of a convex boundary against the general nearest-face distance."""
    for arena in (KINDS["circle"], KINDS["obstacles"], KINDS["rectangle"]):
        g = ArenaGeometry.of(env(arena))
        (x0, x1), (y0, y1) = g.extent
        z = z_of(np.random.default_rng(3).uniform((x0, y0), (x1, y1), size=(4000, 2)))
        d, _ = g.nearest_face(z)
        free = g.in_free_area(z)
        np.testing.assert_allclose(g.clearance(z)[free], d[free], atol=1e-12)
        assert np.array_equal(g.clearance(z) >= 0, free | (d == 0))


def test_clearance_below_is_exact_where_it_matters():
    g = ArenaGeometry.of(env(KINDS["obstacles"]))
    z = z_of(np.random.default_rng(4).uniform(-3.3, 3.3, size=(20000, 2)))
    exact, fast = g.clearance(z), g.clearance_below(z, 0.5)
    near = exact < 0.5
    assert np.array_equal(fast[near], exact[near]) and (fast[~near] >= 0.5).all()


def test_push_out_moves_the_least_way_off_a_face():
    g = ArenaGeometry.of(env({}))
    z = np.array([3.1 + 0.3j, -3.3 - 1j, 3.15 + 3.15j, 0.2 + 0.1j])  # inside the margin, behind a wall, a corner, free
    out = g.push_out(z, 0.2855)
    np.testing.assert_allclose(out, [2.9145 + 0.3j, -2.9145 - 1j, 2.9145 + 2.9145j, 0.2 + 0.1j], atol=1e-12)
    g2 = ArenaGeometry.of(env(KINDS["obstacles"]))
    z = z_of(np.random.default_rng(5).uniform(-3.3, 3.3, size=(5000, 2)))
    moved = g2.push_out(z, 0.2855)
    assert (g2.clearance(moved) >= 0.2855 - 1e-9).all()
    fine = g2.clearance(z) >= 0.2855
    assert np.array_equal(moved[fine], z[fine])


def test_polygon_helpers():
    square = np.array([0, 1, 1 + 1j, 1j])
    assert is_simple(square) and signed_area(square) == 1.0 and signed_area(square[::-1]) == -1.0
    assert not is_simple(np.array([0, 1 + 1j, 1, 1j]))  # a bow tie
    # a clockwise polygon is turned around
    cw = from_dict(ArenaConfig, {"shape": "polygon", "vertices": [[0, 0], [0, 3], [3, 3], [3, 0]]})
    assert signed_area(polygons_of(cw)[0]) == pytest.approx(9.0)


# --- bad arenas -------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("arena", "extra", "message"),
    [
        ({"shape": "polygon", "vertices": [[0, 0], [2, 2], [2, 0], [0, 2]]}, {}, "expected a simple polygon"),
        ({"shape": "polygon", "vertices": [[0, 0], [1, 0]]}, {}, "at least 3 vertices"),
        # two triangles meeting at a vertex that lies on another side: touching, not crossing
        ({"shape": "polygon", "vertices": [[-3, -3], [3, -3], [3, 3], [0, -3], [-3, 3]]}, {}, "expected a simple polygon"),
        ({"obstacles": [{"centre": [3.3, 0.0]}]}, {}, "expected it wholly inside"),
        ({"walls": [{"start": [-4, 0], "end": [0, 0]}]}, {}, "expected it wholly inside"),
        ({"side_m": 0.9}, {}, "too small for the robot"),
        ({"shape": "circle", "side_m": 1.0}, {}, "too small for the robot"),
        ({"obstacles": [{"kind": "cylinder", "centre": [0, 0], "radius_m": 1.2}]}, {}, "start region"),
        ({"shape": "rectangle", "width_m": 3.0}, {}, "needs width_m and height_m"),
        ({"shape": "hexagon"}, {}, "expected square, rectangle, circle or polygon"),
        ({"obstacles": [{"kind": "cone"}]}, {}, "expected 'box' or 'cylinder'"),
        ({"obstacles": [{"centre": [1, "a"]}]}, {}, "expected a point [x, y]"),
        ({"shape": "circle"}, {"robot": {"forward_speed_mps": 1.5}}, "expected a step shorter"),
    ],
)
def test_bad_arenas_are_config_errors(arena, extra, message):
    with pytest.raises(ConfigError, match=message.replace("[", r"\[")):
        env(arena, **extra)


def test_the_start_region_free_takes_any_roomy_point():
    cfg = env(KINDS["obstacles"], start_region="free")
    pos = draw_episodes(np.random.default_rng(0), 4000, cfg).start_pos
    room = ArenaGeometry.of(cfg).clearance(z_of(pos))
    assert room.min() >= cfg.robot.half_length_m and np.abs(pos).max() > 2.5  # not only the centre
    again = draw_episodes(np.random.default_rng(0), 4000, cfg).start_pos
    assert np.array_equal(pos, again)


# --- many trajectories --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", list(KINDS))
def test_10000_kinematic_trajectories_stay_in_the_free_area_and_cover_it(kind):
    from trajgen.dataset.manifest import free_bins

    cfg = env(KINDS[kind], backend="kinematic")
    fields = record_kinematic(draw_episodes(np.random.default_rng(7), 10_000, cfg), cfg)
    g = ArenaGeometry.of(cfg)
    pos = fields["target_pos"].reshape(-1, 2).astype(np.float64)
    # float32 storage rounds a position by up to 2.4e-7 m
    assert g.clearance(z_of(pos)).min() >= cfg.robot.half_width_m - 1e-6
    (x0, x1), (y0, y1) = g.extent
    hw = cfg.robot.half_width_m
    ex, ey = np.linspace(x0 + hw, x1 - hw, 17), np.linspace(y0 + hw, y1 - hw, 17)
    counts, _, _ = np.histogram2d(pos[:, 0], pos[:, 1], bins=[ex, ey])
    c = counts[free_bins(g, ex, ey)]
    assert c.min() > 0 and c.std() / c.mean() <= 0.3


def test_acute_corners_and_a_thin_wall_at_the_top_speed_hold_the_kinematic_robot():
    """A robot driven into a corner sharper than 90° stops rather than enter a wall; a step just short of the
    half-width (the longest allowed) never jumps a 2 cm wall."""
    triangle = {"shape": "polygon", "vertices": [[-4, -1.5], [4, 0], [-4, 1.5]]}  # a 21° corner at (4, 0)
    thin = {"walls": [{"start": [0, -3.2], "end": [0, 3.0], "thickness_m": 0.02}]}
    for arena, speed in ((triangle, 0.5), (thin, 1.4)):  # 1.4 m/s × 0.2 s = 0.28 m < 0.2855 m
        cfg = env(arena, backend="kinematic", start_region="free", robot={"forward_speed_mps": speed})
        f = record_kinematic(draw_episodes(np.random.default_rng(11), 3000, cfg), cfg)
        x = np.concatenate([f["init_pos"][:, None], f["target_pos"]], axis=1).astype(np.float64)
        assert ArenaGeometry.of(cfg).clearance(z_of(x)).min() >= cfg.robot.half_width_m - 1e-6
        if arena is thin:  # the wall splits the arena in two halves, x < 0 and x > 0, except past its end
            low = x[..., 1] < 2.5
            side = np.sign(x[..., 0])
            assert ((side[:, 1:] != side[:, :-1]) & low[:, 1:] & low[:, :-1]).sum() == 0
    with pytest.raises(ConfigError, match="expected a step shorter than 0.2855 m"):
        env(thin, robot={"forward_speed_mps": 1.5})


@pytest.mark.parametrize("kind", ["circle", "obstacles", "polygon"])
def test_physics_trajectories_never_enter_a_wall(kind):
    """A few physics trajectories per arena here; docs/trajgen.md gives 500 per arena from bench/trajgen_arenas.py."""
    from trajgen.backends import make_backend

    cfg = env(KINDS[kind], start_region="free", n_steps=60)
    backend = make_backend(cfg)
    try:
        draws = draw_episodes(np.random.default_rng(8), 6, cfg)
        pos = np.concatenate([record(backend, draws[i : i + 1], cfg)["target_pos"][0] for i in range(6)])
    finally:
        backend.close()
    # the body is a box, so its centre keeps at least the half-width from a face (less a contact's give)
    assert ArenaGeometry.of(cfg).clearance(z_of(pos)).min() > cfg.robot.half_width_m - 0.02


@pytest.mark.parametrize("kind", ["circle", "obstacles", "polygon"])
def test_pybullet_bodies_are_the_polygons(kind):
    """Rays cast by pybullet from inside the arena hit a face of the polygons (the cylinders' 32-gons stand
    around the cylinders by at most 1.4 mm)."""
    from trajgen.physics import PhysicsHusky

    cfg = env(KINDS[kind], start_region="free")
    husky = PhysicsHusky(cfg)
    try:
        g = ArenaGeometry.of(cfg)
        c = husky.client
        starts = draw_episodes(np.random.default_rng(9), 40, cfg).start_pos
        angles = np.random.default_rng(10).uniform(-np.pi, np.pi, len(starts))
        h = cfg.arena.wall_height_m / 2
        frm = [[x, y, h] for x, y in starts]
        to = [[x + 30 * math.cos(a), y + 30 * math.sin(a), h] for (x, y), a in zip(starts, angles, strict=True)]
        c.removeBody(husky.robot)  # only the static bodies are left to hit
        hits = c.rayTestBatch(frm, to)
    finally:
        husky.close()
    bodies = set(husky.walls)
    points = np.array([hit[3][:2] for hit in hits])
    assert all(hit[0] in bodies for hit in hits)
    np.testing.assert_allclose(g.nearest_face(z_of(points))[0], 0.0, atol=2e-3)


# --- files and ids ----------------------------------------------------------------------------------------------


def test_the_config_hash_of_a_square_dataset_is_the_one_before_arenas():
    """Recorded before ArenaConfig grew shapes: a dataset begun then still resumes."""
    assert GenerationConfig().content_hash() == "11c8fdad84963971a3050c4d06a84e066b3ba6805b3e1a689e2c0000ae1ad64c"
    cfg = from_dict(GenerationConfig, {"env": {"backend": "kinematic", "n_steps": 50}, "seed": 3})
    assert cfg.content_hash() == "e17c8d18ab66190fe23c75a07e206e564cefd6e28714d4a7650ebb33d8adab89"
    circle = dataclasses.replace(cfg, env=env(KINDS["circle"], backend="kinematic", n_steps=50))
    assert circle.content_hash() != cfg.content_hash()


@pytest.mark.parametrize("env_id", list(ARENAS))
@pytest.mark.parametrize("backend", ["kinematic", "physics"])
@pytest.mark.filterwarnings("ignore:.*needs a display")
def test_every_registered_arena_passes_check_env_and_renders_it(env_id, backend):
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    e = gym.make(env_id, backend=backend, render_mode="rgb_array")
    try:
        check_env(e.unwrapped, skip_render_check=True)
        obs, _ = e.reset(seed=3)
        cfg = e.unwrapped.config
        assert cfg.arena == from_dict(ArenaConfig, ARENAS[env_id])
        assert ArenaGeometry.of(cfg).clearance(z_of(obs["position"]))[0] >= cfg.robot.half_length_m
        img = e.render()
        assert img.shape == (320, 320, 3) and img.dtype == np.uint8
        if backend == "kinematic" and cfg.arena.obstacles:  # the numpy drawing fills an obstacle's footprint
            from trajgen.plots import Canvas

            canvas = Canvas(cfg.arena, 320)
            r, col = canvas.to_px(np.array([complex(*cfg.arena.obstacles[1].centre)]))
            assert tuple(img[int(round(r[0])), int(round(col[0]))]) == (150, 130, 120)
    finally:
        e.close()


def test_gym_make_takes_any_arena():
    import gymnasium as gym

    e = gym.make("trajgen/HuskySquare-v0", backend="kinematic", arena={"shape": "circle", "side_m": 5.0})
    assert e.unwrapped.config.arena.shape == "circle"
    assert e.unwrapped.observation_space["position"].high.tolist() == [2.5, 2.5]
    with pytest.raises(ValueError, match="from every wall and obstacle"):
        e.reset(options={"position": [2.3, 0.0]})
    e.close()
