"""The arena geometry (datasets/FORMAT.md, "Arena geometry"): parsing, rasterising, reading, NaN outside the free
area, border scores against the real walls, and the outline on the report's rate maps.

Checked against brute force (half-plane tests of a regular polygon, rectangles of an L shape, densely sampled
segments), hand-counted bins, and the default border score, which the wall path must reproduce on a square.
"""

from __future__ import annotations

import json

import h5py
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

import gridstats as gs
from gridstats.cli import app
from gridstats.geometry import (
    bin_centres,
    free_mask,
    parse_geometry,
    points_in_polygon,
    polyline_distance,
    wall_distances,
)
from gridstats.io import read_activations

L = 3.2


def square_block(a=L, holes=(), clearance=0.41):
    """A square arena of half side ``a`` (m): one wall per side, and each hole as one closed wall."""
    corners = [[-a, -a], [a, -a], [a, a], [-a, a]]
    walls = [[corners[i], corners[(i + 1) % 4]] for i in range(4)]
    walls += [[*map(list, h), list(h[0])] for h in holes]
    return {"version": 1, "shape": "square", "extent_m": [[-a, a], [-a, a]], "boundary_m": corners,
            "holes_m": [list(map(list, h)) for h in holes], "walls_m": walls, "clearance_m": clearance}  # fmt: skip


def circle_vertices(R, n=64):
    """The regular n-gon whose sides touch the circle of radius R from outside, a vertex every 2π/n from π/n."""
    a = (np.arange(n) + 0.5) * 2 * np.pi / n
    return np.stack([np.cos(a), np.sin(a)], axis=1) * (R / np.cos(np.pi / n))


def circle_block(R=L, n=64, clearance=0.41):
    """A circular arena: the n-gon as boundary and its four quarter arcs (from the touching points) as walls."""
    v = circle_vertices(R, n)
    q = n // 4
    touch = [[R, 0.0], [0.0, R], [-R, 0.0], [0.0, -R]]
    walls = [[touch[k], *v[k * q : (k + 1) * q].tolist(), touch[(k + 1) % 4]] for k in range(4)]
    return {"version": 1, "shape": "circle", "extent_m": [[-R, R], [-R, R]], "boundary_m": v.tolist(),
            "holes_m": [], "walls_m": walls, "clearance_m": clearance}  # fmt: skip


def inside_regular_polygon(p, R, n=64):
    """Brute force: inside the n-gon of circle_vertices iff on the inner side of each of its n sides."""
    normals = np.arange(n) * 2 * np.pi / n  # each side's outward normal points at its touching point
    proj = p[..., :1] * np.cos(normals) + p[..., 1:] * np.sin(normals)
    return (proj < R).all(axis=-1)


# ------------------------------------------------------------------------------------ point in polygon
def test_points_in_polygon_match_brute_force_for_a_square_an_l_shape_and_a_64_gon(rng):
    p = rng.uniform(-4, 4, (20_000, 2))
    sq = np.array([[-1.0, -1.5], [2.0, -1.5], [2.0, 1.0], [-1.0, 1.0]])
    want = (p[:, 0] > -1) & (p[:, 0] < 2) & (p[:, 1] > -1.5) & (p[:, 1] < 1)
    np.testing.assert_array_equal(points_in_polygon(p, sq), want)
    np.testing.assert_array_equal(points_in_polygon(p, sq[::-1]), want)  # orientation does not matter
    ell = np.array([[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3]], dtype=float)  # non-convex
    want = ((p[:, 0] > 0) & (p[:, 0] < 3) & (p[:, 1] > 0) & (p[:, 1] < 1)) | (
        (p[:, 0] > 0) & (p[:, 0] < 1) & (p[:, 1] > 0) & (p[:, 1] < 3))
    np.testing.assert_array_equal(points_in_polygon(p, ell), want)
    inside = points_in_polygon(p, circle_vertices(3.0))
    np.testing.assert_array_equal(inside, inside_regular_polygon(p, 3.0))
    r = np.hypot(p[:, 0], p[:, 1])
    assert inside[r < 3.0].all() and not inside[r > 3.0 / np.cos(np.pi / 64)].any()  # the circle it touches
    assert points_in_polygon(p.reshape(100, 200, 2), ell).shape == (100, 200)


def test_polyline_distance_matches_the_analytic_distance_and_dense_sampling(rng):
    p = rng.uniform(-3, 3, (5000, 2))
    d = polyline_distance(p, [[-1.0, -1.0], [1.0, -1.0]])
    want = np.where(np.abs(p[:, 0]) <= 1, np.abs(p[:, 1] + 1), np.hypot(np.abs(p[:, 0]) - 1, p[:, 1] + 1))
    np.testing.assert_allclose(d, want, rtol=0, atol=1e-12)
    line = rng.uniform(-2, 2, (7, 2))
    t = np.linspace(0, 1, 10_001)[:, None, None]
    dense = (line[:-1] + t * np.diff(line, axis=0)).reshape(-1, 2)
    q = p[:1000]  # 1,000 points x 60,006 samples, 100 points at a time (all at once held 9.6 GB)
    brute = np.concatenate([np.sqrt(((q[i:i + 100, None, :] - dense[None]) ** 2).sum(-1)).min(axis=1)
                            for i in range(0, len(q), 100)])
    np.testing.assert_allclose(polyline_distance(q, line), brute, rtol=0, atol=5e-4)  # sampling step < 5.7e-4 m
    assert (polyline_distance(q, line) <= brute + 1e-12).all()


# ----------------------------------------------------------------------------------------- rasterising
def test_free_mask_of_a_square_with_one_square_hole_counts_the_bins_and_keeps_rows_as_y():
    hole = [[0.2, -0.4], [0.6, -0.4], [0.6, 0.0], [0.2, 0.0]]  # x bins 12..15, y bins 6..9 of 20 over [-1, 1]
    g = parse_geometry(square_block(1.0, holes=[hole]))
    free = free_mask(g, g.extent_m, 20)
    assert free.shape == (20, 20) and free.sum() == 400 - 16
    assert not free[6:10, 12:16].any() and free[10:, :].all() and free[:, :12].all()
    (x0, x1), (y0, y1) = g.extent_m
    c = bin_centres(g.extent_m, (20, 20))
    assert c[0, 0].tolist() == pytest.approx([-0.95, -0.95]) and c[19, 0].tolist() == pytest.approx([-0.95, 0.95])
    # rectangular bins and another extent: the test is in metres
    free = free_mask(g, ((-1.0, 1.0), (-2.0, 2.0)), (40, 10))
    assert free.sum() == 10 * 20 - 2 * 4  # y bins of 0.1 m inside [-1, 1]; the hole covers 2 x-bins x 4 y-bins


def test_free_mask_of_a_circle_counts_what_the_half_plane_test_counts():
    g = parse_geometry(circle_block(3.2))
    free = free_mask(g, g.extent_m, 64)
    want = inside_regular_polygon(bin_centres(g.extent_m, 64), 3.2)
    np.testing.assert_array_equal(free, want)
    assert abs(free.sum() - np.pi * 32**2) < 2 * np.pi * 32  # about the disc's area in bins


def test_wall_distances_of_a_square_are_the_distances_to_its_sides_in_metres_and_bins():
    g = parse_geometry(square_block(1.0))
    d = wall_distances(g, g.extent_m, 20)
    c = bin_centres(g.extent_m, 20)
    assert d.shape == (4, 20, 20)
    np.testing.assert_allclose(d[0], c[..., 1] + 1, atol=1e-12)  # the wall y = -1 (row 0 is the lowest y)
    np.testing.assert_allclose(d[1], 1 - c[..., 0], atol=1e-12)  # x = +1
    np.testing.assert_allclose(wall_distances(g, g.extent_m, 20, in_bins=True)[0][:, 3], np.arange(20) + 0.5)


# -------------------------------------------------------------------------------------------- parsing
@pytest.mark.parametrize(
    "change, words",
    [
        ({"version": 2}, "expected geometry version 1, got 2"),
        ({"version": True}, "expected geometry version 1, got True"),
        ({"boundary_m": [[0, 0], [1, 0]]}, "boundary_m as a list of at least 3 [x, y] points in metres, got 2 points"),
        ({"boundary_m": [[0, 0], [1, 0], [1, None]]}, "boundary_m as a list"),
        ({"boundary_m": [[0, 0], [1, 0], [1, float("nan")]]}, "expected finite numbers in geometry boundary_m"),
        ({"holes_m": [[[0, 0], [1, 0]]]}, "holes_m[0] as a list of at least 3"),
        ({"walls_m": []}, "expected geometry walls_m as a list of at least 1"),
        ({"walls_m": [[[0, 0]]]}, "walls_m[0] as a list of at least 2"),
        ({"extent_m": [[1, -1], [-1, 1]]}, "expected geometry extent_m as ((xmin, xmax), (ymin, ymax))"),
        ({"clearance_m": -1}, "expected geometry clearance_m as a finite number of metres >= 0, got -1"),
        ({"shape": 3}, "expected geometry shape as a name"),
    ],
)
def test_a_malformed_block_is_one_expected_got_error(change, words):
    with pytest.raises(gs.GridstatsInputError) as e:
        parse_geometry(json.dumps({**square_block(), **change}))
    assert str(e.value).startswith("expected") and words in str(e.value) and "\n" not in str(e.value)


def test_parsing_accepts_text_bytes_a_mapping_and_a_json_string_of_it_and_refuses_the_rest():
    b = circle_block()
    g = parse_geometry(b)
    for form in (json.dumps(b), json.dumps(b).encode(), json.dumps(json.dumps(b)), g):
        assert parse_geometry(form) == g
    assert g.to_dict() == json.loads(json.dumps(b)) and hash(g) == hash(parse_geometry(b))
    for bad, words in (("{'version': 1}", "expected 'geometry' to be a JSON object"), ("[1, 2]", "JSON object"),
                       ({"version": 1}, "expected geometry keys ['shape'")):  # fmt: skip
        with pytest.raises(gs.GridstatsInputError, match=words.replace("[", r"\[")):
            parse_geometry(bad)


# --------------------------------------------------------------------------------------------- reading
@pytest.fixture
def walk(synth, rng):
    pos, hd = synth.random_walk(20_000, rng)
    act = np.stack([np.exp(-(pos[:, 0] - 3.2) ** 2 / 0.5), rng.uniform(0, 1, 20_000)], axis=1)
    return pos.reshape(10, -1, 2).astype(np.float32), hd.reshape(10, -1).astype(np.float32), act.reshape(10, -1, 2)


def _write(path, walk, geometry, *, as_attribute=False):
    pos, hd, act = walk
    if path.suffix == ".npz":
        np.savez(path, activations=act, positions=pos, headings=hd, geometry=geometry)
    elif path.suffix == ".h5":
        with h5py.File(path, "w") as f:
            f["activations"], f["positions"], f["headings"] = act, pos, hd
            if as_attribute:
                f.attrs["geometry"] = geometry
            else:
                f["geometry"] = geometry  # a scalar UTF-8 string dataset, as slgcm writes strings
    else:
        cols = {}
        for k, a in (("activations", act), ("positions", pos), ("headings", hd)):
            col = pa.array(a.reshape(-1))
            for d in reversed(a.shape[1:]):
                col = pa.FixedSizeListArray.from_arrays(col, d)
            cols[k] = col
        pq.write_table(pa.table(cols).replace_schema_metadata({"geometry": geometry}), path)


@pytest.mark.parametrize("name, attr", [("a.npz", False), ("a.h5", False), ("a.h5", True), ("a.parquet", False)])
def test_geometry_round_trips_through_every_format_and_sets_the_extent(tmp_path, walk, name, attr):
    block = circle_block(3.3)
    _write(tmp_path / name, walk, json.dumps(block), as_attribute=attr)
    d = read_activations(tmp_path / name)
    assert d["geometry"] == parse_geometry(block) and d["geometry"].shape == "circle"
    assert d["extent"] == ((-3.3, 3.3), (-3.3, 3.3))  # the geometry's extent_m, not the positions' range
    assert read_activations(tmp_path / name, extent=((-4, 4), (-4, 4)))["extent"] == ((-4, 4), (-4, 4))


def test_a_file_without_geometry_reads_none(tmp_path, walk):
    np.savez(tmp_path / "a.npz", activations=walk[2], positions=walk[0])
    assert read_activations(tmp_path / "a.npz")["geometry"] is None


@pytest.mark.parametrize("suffix", [".npz", ".h5", ".parquet"])
def test_a_malformed_geometry_is_one_line_and_exit_2_from_the_cli(tmp_path, walk, suffix):
    path = tmp_path / f"a{suffix}"
    _write(path, walk, json.dumps({**square_block(), "version": 2}))
    r = CliRunner().invoke(app, ["score", str(path), "--out", str(tmp_path / "s.parquet")])
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert r.exit_code == 2 and len(lines) == 1, r.output
    assert lines[0].startswith(f"gridstats: error: {path}: expected geometry version 1, got 2")
    assert not (tmp_path / "s.parquet").exists()
    _write(path, walk, "not json")
    r = CliRunner().invoke(app, ["score", str(path), "--out", str(tmp_path / "s.parquet")])
    assert r.exit_code == 2 and "expected 'geometry' to be a JSON object in a string, got 'not json'" in r.output
