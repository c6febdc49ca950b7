"""The arena geometry (datasets/FORMAT.md, "Arena geometry"): read from the manifest, place cells over the free area,
carried by the checkpoint into every activation file, and refused where it differs from the training arena."""

import json
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pyarrow.parquet as pq
import pytest
import torch

from slgcm.data.manifest import read_manifest
from slgcm.errors import ConfigError, DatasetError
from slgcm.model.cells import PlaceCells
from slgcm.model.geometry import Geometry, parse_geometry, points_in_polygon
from slgcm.outputs.export import export_activations
from slgcm.training.build import build_parts, load_checkpoint

BIN = Path(sys.executable).parent
HALF = 1.0  # the fixture datasets' arena is [-1, 1]^2 (side 2 m)


def circle_block(n=64):
    """A circle as FORMAT.md writes it: the regular n-gon around it, counter-clockwise from (R, 0), its vertices on
    the arena's bounding box (R = HALF, so the inscribed circle has radius HALF·cos(π/n))."""
    a = 2 * np.pi * np.arange(n) / n
    boundary = np.stack([HALF * np.cos(a), HALF * np.sin(a)], 1)
    quarters = [boundary[i * n // 4: (i + 1) * n // 4 + 1].tolist() for i in range(3)]
    quarters.append(np.concatenate([boundary[3 * n // 4:], boundary[:1]]).tolist())
    return {"version": 1, "shape": "circle", "extent_m": [[-HALF, HALF], [-HALF, HALF]],
            "boundary_m": boundary.tolist(), "holes_m": [], "walls_m": quarters, "clearance_m": 0.05}


HOLE = [[0.2, 0.2], [0.6, 0.2], [0.6, 0.6], [0.2, 0.6]]


def square_block(holes=()):
    sq = [[-HALF, -HALF], [HALF, -HALF], [HALF, HALF], [-HALF, HALF]]
    walls = [[sq[i], sq[(i + 1) % 4]] for i in range(4)] + [[*h, h[0]] for h in holes]
    return {"version": 1, "shape": "square", "extent_m": [[-HALF, HALF], [-HALF, HALF]], "boundary_m": sq,
            "holes_m": [list(h) for h in holes], "walls_m": walls, "clearance_m": 0.05}


def with_geometry(root, block):
    """Add (or replace) the manifest's geometry block, as trajgen's writer will."""
    path = Path(root) / "manifest.json"
    m = json.loads(path.read_text())
    m["geometry"] = block
    path.write_text(json.dumps(m, indent=1))
    return Path(root)


def _centres(compose_cfg, root, n=4000, seed=0):
    m = read_manifest(root)
    cfg = compose_cfg(f"data.root={root}", f"cells.place.n_cells={n}", f"seed={seed}")
    place, _, _ = build_parts(cfg, m.extent, None if m.geometry is None else m.geometry.to_json())
    return place.centres.numpy().astype(np.float64)


# --- the free area -----------------------------------------------------------------------------------------------

def test_points_in_polygon_even_odd():
    sq = np.array([[0, 0], [2, 0], [2, 2], [0, 2]], float)
    pts = np.array([[1, 1], [3, 1], [-0.1, 1], [1, 2.5], [1.999, 0.001]])
    assert points_in_polygon(pts, sq).tolist() == [True, False, False, False, True]
    # a concave polygon (an L) and the orientation does not matter
    ell = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], float)
    pts = np.array([[0.5, 1.5], [1.5, 1.5], [1.5, 0.5]])
    assert points_in_polygon(pts, ell).tolist() == [True, False, True]
    assert points_in_polygon(pts, ell[::-1]).tolist() == [True, False, True]
    g = parse_geometry(square_block([HOLE]))
    assert g.contains(np.array([[0.4, 0.4], [0.0, 0.0], [-0.9, 0.9]])).tolist() == [False, True, True]


def test_circle_manifest_puts_every_centre_inside_at_uniform_density(make_dataset, compose_cfg):
    root = with_geometry(make_dataset("circle"), circle_block())
    m = read_manifest(root)
    assert m.geometry is not None and m.geometry.shape == "circle" and len(m.geometry.boundary) == 64
    np.testing.assert_array_equal(m.extent, [[-HALF, HALF], [-HALF, HALF]])  # the arena is unchanged
    c = _centres(compose_cfg, root)
    r = np.hypot(c[:, 0], c[:, 1])
    assert points_in_polygon(c, np.array(circle_block()["boundary_m"])).all()
    assert r.max() <= HALF
    # Uniform over the 64-gon (area 32 sin(π/32) R²): the disc of half the inscribed radius holds
    # π cos²(π/64) / 4 of the polygon's area / (32 sin(π/32)) ≈ 0.25; 4 binomial standard deviations either way.
    inner = HALF * np.cos(np.pi / 64) / 2
    p = np.pi * inner**2 / (32 * np.sin(np.pi / 32) * HALF**2)
    n = len(c)
    assert abs((r < inner).mean() - p) < 4 * np.sqrt(p * (1 - p) / n), ((r < inner).mean(), p)
    # and no direction is favoured: the four quadrants hold a quarter each
    quads = np.bincount((c[:, 0] > 0) * 2 + (c[:, 1] > 0), minlength=4) / n
    assert np.all(np.abs(quads - 0.25) < 4 * np.sqrt(0.25 * 0.75 / n)), quads
    # the same seed gives the same centres; another seed others
    np.testing.assert_array_equal(c, _centres(compose_cfg, root))
    assert not np.array_equal(c, _centres(compose_cfg, root, seed=1))


def test_square_with_a_hole_leaves_the_hole_empty(make_dataset, compose_cfg):
    root = with_geometry(make_dataset("hole"), square_block([HOLE]))
    c = _centres(compose_cfg, root)
    in_hole = (c[:, 0] > 0.2) & (c[:, 0] < 0.6) & (c[:, 1] > 0.2) & (c[:, 1] < 0.6)
    assert not in_hole.any()
    assert np.abs(c).max() <= HALF
    # the band beside the hole keeps the density of the rest: 0.4 x 0.4 m of 4 - 0.16 m² (binomial, 4 sd)
    beside = (c[:, 0] > 0.2) & (c[:, 0] < 0.6) & (c[:, 1] > -0.6) & (c[:, 1] < -0.2)
    p = 0.16 / (4 - 0.16)
    assert abs(beside.mean() - p) < 4 * np.sqrt(p * (1 - p) / len(c))


def test_no_geometry_centres_are_the_old_draw_bit_for_bit(make_dataset, compose_cfg):
    root = make_dataset("plain")
    assert read_manifest(root).geometry is None
    got = _centres(compose_cfg, root, n=256, seed=5)
    # the formula of every run before geometries (slgcm.model.cells before issue 16), computed here
    rng = np.random.default_rng(np.random.SeedSequence(5, spawn_key=(0,)))
    extent = np.array([[-HALF, HALF], [-HALF, HALF]])
    old = extent[:, 0] + rng.uniform(size=(256, 2)) * (extent[:, 1] - extent[:, 0])
    np.testing.assert_array_equal(got, torch.as_tensor(old, dtype=torch.float32).numpy().astype(np.float64))
    # a square arena written with its geometry block draws the same centres (its free area is the whole box)
    sq = with_geometry(make_dataset("square"), square_block())
    np.testing.assert_array_equal(_centres(compose_cfg, sq, n=256, seed=5), got)
    # and on another extent, the direct constructor too
    ext = [[-3.2, 3.2], [-1.0, 2.0]]
    rng = np.random.default_rng(np.random.SeedSequence(9, spawn_key=(0,)))
    e = np.array(ext)
    old = e[:, 0] + rng.uniform(size=(100, 2)) * (e[:, 1] - e[:, 0])
    assert torch.equal(PlaceCells(100, 0.1, ext, seed=9).centres, torch.as_tensor(old, dtype=torch.float32))
    assert PlaceCells(100, 0.1, ext, seed=9).geometry is None


def test_dos_targets_and_an_empty_free_area():
    """The centre-surround check probes the free area only (the corners outside a circle are never visited);
    a boundary all hole leaves no room for a centre: one line, not an endless loop."""
    circle = json.dumps(circle_block())
    pc = PlaceCells(256, 0.35, [[-HALF, HALF], [-HALF, HALF]], seed=0, targets="dos", geometry=circle)
    code = pc.code(torch.zeros(3, 2))
    assert torch.allclose(code.sum(-1), torch.ones(3)) and pc.geometry is not None
    full = square_block([square_block()["boundary_m"]])
    with pytest.raises(ConfigError, match="expected a free area that holds 8 random points, got 0"):
        PlaceCells(8, 0.1, [[-HALF, HALF], [-HALF, HALF]], seed=0, geometry=json.dumps(full))


def _bad(block, key, value):
    block = json.loads(json.dumps(block))
    if value is KeyError:
        del block[key]
    else:
        block[key] = value
    return block


@pytest.mark.parametrize("block,msg", [
    (_bad(circle_block(), "version", 2), r"expected geometry.version in \[1\], got 2"),
    (_bad(circle_block(), "version", KeyError), r"expected geometry.version in \[1\], got None"),
    (_bad(circle_block(), "boundary_m", [[1, 0], [0, 1]]), "expected geometry.boundary_m to be a polygon"),
    (_bad(circle_block(), "boundary_m", [[1, 0], [0, 1], [-1, "x"]]), "expected geometry.boundary_m to be a polygon"),
    (_bad(circle_block(), "boundary_m", KeyError), "expected geometry.boundary_m to be a polygon, .*got None"),
    (_bad(circle_block(), "boundary_m", [[-1, -1], [0, 0], [1, 1]]), "expected geometry.boundary_m to enclose"),
    (_bad(circle_block(), "extent_m", [[-2, 2], [-2, 2]]), "expected geometry.extent_m equal to the arena bounds"),
    (_bad(circle_block(), "extent_m", [[-1, 1]]), r"expected geometry.extent_m to be \[\[xmin, xmax\]"),
    (_bad(square_block(), "boundary_m", [[-0.5, -1], [1, -1], [1, 1], [-0.5, 1]]),
     "expected geometry.boundary_m with the bounding box extent_m"),
    (_bad(square_block(), "holes_m", [[[0, 0], [1, 0]]]), r"expected geometry.holes_m\[0\] to be a polygon"),
    (_bad(square_block(), "holes_m", {"a": 1}), "expected geometry.holes_m to be a list of polygons"),
    (_bad(square_block(), "walls_m", [[[0, 0]]]), "expected geometry.walls_m to be a list of polylines"),
    ("circle", "expected 'geometry' to be an object, got circle"),
])
def test_a_malformed_geometry_is_one_clear_error(make_dataset, block, msg):
    root = with_geometry(make_dataset("bad"), block)
    with pytest.raises(DatasetError, match=msg) as info:
        read_manifest(root)
    text = str(info.value)
    assert "\n" not in text and f"in {root}/manifest.json" in text and ", got " in text


def test_a_nan_vertex_and_a_null_block(make_dataset):
    """json writes NaN (Python's json reads it back); null is read as no geometry."""
    block = circle_block()
    block["boundary_m"][3][0] = float("nan")
    root = with_geometry(make_dataset("nan"), block)
    with pytest.raises(DatasetError, match="expected geometry.boundary_m to be a polygon, a list of at least 3 "
                                           "finite"):
        read_manifest(root)
    assert read_manifest(with_geometry(root, None)).geometry is None


def test_same_free_area_ignores_start_vertex_orientation_and_rounding():
    a = parse_geometry(circle_block())
    b = circle_block()
    b["boundary_m"] = np.round(np.roll(np.array(b["boundary_m"])[::-1], 5, axis=0), 5).tolist()
    assert a.same_free_area(parse_geometry(b))
    assert Geometry.rectangle([[-HALF, HALF], [-HALF, HALF]]).same_free_area(parse_geometry(square_block()))
    assert not a.same_free_area(parse_geometry(square_block()))
    assert not parse_geometry(square_block()).same_free_area(parse_geometry(square_block([HOLE])))


# --- through training, the checkpoint and export -----------------------------------------------------------------

def in_arena(root, half):
    """Set the manifest's arena to the square [-half, half]^2 (the walks written stay where they are)."""
    path = Path(root) / "manifest.json"
    m = json.loads(path.read_text())
    m["arena"] = {"side_m": 2 * half, "xmin": -half, "xmax": half, "ymin": -half, "ymax": half}
    path.write_text(json.dumps(m, indent=1))
    return Path(root)


@pytest.fixture(scope="module")
def circle_run(tmp_path_factory, dataset_writer, train_smoke):
    """A smoke network trained for 20 steps on a circle-arena dataset (the fixture's walks over a 1.4 m square, to
    ±0.686 m, inside the circle of radius 1 m its manifest gives), snapshots on: (dataset, last.ckpt, run dir)."""
    base = tmp_path_factory.mktemp("geom")
    root = with_geometry(in_arena(dataset_writer(base / "circle", side=1.4), HALF), circle_block())
    out = base / "run"
    return root, train_smoke(root, out, seed=3, snapshot_every=20), out


def _geometry_key(path):
    if path.suffix == ".h5":
        with h5py.File(path) as f:
            return f["geometry"][()].decode() if "geometry" in f else None
    if path.suffix == ".npz":
        with np.load(path) as z:
            return str(z["geometry"]) if "geometry" in z.files else None
    meta = pq.read_schema(path).metadata
    return meta[b"geometry"].decode() if b"geometry" in meta else None


def test_the_checkpoint_carries_the_geometry_and_rebuilds_the_centres(circle_run):
    root, ckpt, _ = circle_run
    raw = torch.load(ckpt, map_location="cpu", weights_only=False)
    manifest_block = json.loads((root / "manifest.json").read_text())["geometry"]
    assert json.loads(raw["slgcm"]["geometry"]) == manifest_block
    loaded = load_checkpoint(ckpt)
    assert loaded.place.geometry is not None and loaded.place.geometry.block == manifest_block
    assert torch.equal(loaded.place.centres, raw["state_dict"]["place.centres"])
    # the checkpoint alone draws the same centres again (what the state dict then loads over)
    again = PlaceCells(32, 0.05, [[-HALF, HALF], [-HALF, HALF]], seed=3, geometry=raw["slgcm"]["geometry"])
    assert torch.equal(again.centres, loaded.place.centres)
    assert points_in_polygon(loaded.place.centres.numpy(), np.array(manifest_block["boundary_m"])).all()


@pytest.mark.parametrize("suffix", [".h5", ".npz", ".parquet"])
def test_export_writes_the_geometry_in_every_format(circle_run, tmp_path, suffix):
    root, ckpt, _ = circle_run
    manifest_block = json.loads((root / "manifest.json").read_text())["geometry"]
    out = export_activations(ckpt, root, tmp_path / f"acts{suffix}", target_null=tmp_path / f"null{suffix}")
    unt = export_activations(ckpt, root, tmp_path / f"untrained{suffix}", untrained_network=True)
    for path in (out, tmp_path / f"null{suffix}", unt):
        assert json.loads(_geometry_key(path)) == manifest_block, path


def test_snapshots_carry_the_geometry(circle_run):
    root, _, run = circle_run
    snaps = sorted((run / "snapshots").glob("step_*.npz"))
    assert [s.name for s in snaps] == ["step_00000000.npz", "step_00000020.npz"]
    block = json.loads((root / "manifest.json").read_text())["geometry"]
    assert all(json.loads(_geometry_key(s)) == block for s in snaps)


def test_no_geometry_no_key(trained, dataset_parquet, tmp_path):
    for suffix in (".h5", ".npz", ".parquet"):
        out = export_activations(trained, dataset_parquet, tmp_path / f"a{suffix}", target_null=tmp_path / f"n{suffix}")
        assert _geometry_key(out) is None and _geometry_key(tmp_path / f"n{suffix}") is None


def test_a_square_geometry_dataset_is_the_arena_of_a_network_trained_without_one(trained, make_dataset, tmp_path):
    """The default square gets a geometry block from trajgen; networks trained before it still export on it."""
    root = with_geometry(make_dataset("sq"), square_block())
    out = export_activations(trained, root, tmp_path / "a.npz", max_trajectories=4)
    # the key is the dataset's (docs/activations.md): the free area is the one the place cells cover
    assert json.loads(_geometry_key(out)) == square_block()


def test_positions_outside_the_training_free_area_are_refused_whatever_the_data_arena(circle_run, trained,
                                                                                       make_dataset, tmp_path):
    """Issue 17: the data's arena may differ from the training arena; its positions may not leave the training
    free area. The fixture walks fill the 2 m square (to ±0.98 m): outside a circle-trained network's circle, inside
    a square-trained network's square whatever geometry the data's manifest claims."""
    from slgcm.outputs.evaluate import evaluate
    from slgcm.outputs.export import OUTSIDE_TOLERANCE_M, check_data

    _, circle_ckpt, _ = circle_run
    square = make_dataset("square")  # no geometry: the rectangle
    holed = with_geometry(make_dataset("holed"), square_block([HOLE]))
    circle = with_geometry(make_dataset("circle"), circle_block())
    for data in (square, holed):
        with pytest.raises(ConfigError, match="expected positions inside the network's training arena"):
            export_activations(circle_ckpt, data, tmp_path / "x.h5")
        with pytest.raises(ConfigError, match="expected positions inside the network's training arena"):
            evaluate(circle_ckpt, data)
    assert not list(tmp_path.glob("*.h5")) and not list(tmp_path.glob(".*tmp*"))
    # the fraction refused is the fraction of positions beyond the 64-gon (by more than the tolerance)
    loaded = load_checkpoint(circle_ckpt)
    m = read_manifest(square)
    from slgcm.data.shards import read_shard

    arrays = [read_shard(m, s, ("init_pos", "target_pos")) for s in m.split_shards("eval")]
    xy = np.concatenate([np.concatenate([a["init_pos"], a["target_pos"].reshape(-1, 2)]) for a in arrays])
    r = np.hypot(xy[:, 0], xy[:, 1])
    import warnings

    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        got = check_data(loaded, m, "eval", allow_outside=True)
    # the 64-gon lies between its inscribed circle and the circle through its vertices (radius HALF)
    assert got.n_positions == len(xy)
    assert (r > HALF + OUTSIDE_TOLERANCE_M).sum() <= got.n_outside <= (r > HALF * np.cos(np.pi / 64)).sum()
    assert [str(w.message).split(" %")[0] for w in seen] == [f"{100 * got.outside_fraction:.2f}"]
    assert 0.21 < got.outside_fraction < 0.5  # above 1 - π/4 of a uniform square: clipped walks linger at walls
    # a square-trained network accepts data of another arena whose positions lie in its square
    for data in (circle, holed):
        out = export_activations(trained, data, tmp_path / f"{data.name}.npz", max_trajectories=4)
        with np.load(out) as z:
            assert float(z["outside_fraction"]) == 0.0
        assert evaluate(trained, data, max_trajectories=4).n == 4
    # and a circle-trained network accepts a smaller square whose walks stay inside its circle
    small = make_dataset("small", side=1.2)
    assert evaluate(circle_ckpt, small, max_trajectories=4).n == 4
    # on the command line: one line, status 2, naming both extents
    p = subprocess.run([str(BIN / "slgcm-export"), str(circle_ckpt), "--data", str(square), "--out",
                        str(tmp_path / "x.h5")], capture_output=True, text=True, cwd=tmp_path)
    assert p.returncode == 2 and "Traceback" not in p.stderr and p.stderr.strip().count("\n") == 0, p.stderr
    assert "training arena x [-1, 1] y [-1, 1] m (circle of 64 vertices)" in p.stderr, p.stderr
    assert "the data spanning x [-0.98" in p.stderr and "--allow-outside" in p.stderr, p.stderr


def test_outside_counts_holes_and_spares_the_tolerance():
    g = parse_geometry(square_block([HOLE]))
    pts = np.array([[0.0, 0.0], [0.4, 0.4], [0.205, 0.4], [1.005, 0.0], [1.02, 0.0], [-1.009, -1.009]])
    assert g.outside(pts, 0.01).tolist() == [False, True, False, False, True, True]
    assert g.outside(pts).tolist() == [False, True, True, True, True, True]


def test_cli_malformed_geometry_one_line(trained, make_dataset, tmp_path):
    root = with_geometry(make_dataset("bad"), _bad(circle_block(), "version", 7))
    p = subprocess.run([str(BIN / "slgcm-export"), str(trained), "--data", str(root), "--out", str(tmp_path / "a.h5")],
                       capture_output=True, text=True, cwd=tmp_path)
    assert p.returncode == 2 and "Traceback" not in p.stderr and p.stderr.strip().count("\n") == 0, p.stderr
    assert "expected geometry.version in [1], got 7 in" in p.stderr
