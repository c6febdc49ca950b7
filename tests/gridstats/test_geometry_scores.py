"""Scores with an arena geometry: NaN outside the free area, border scores against the real walls (the square's
wall path against the default path; border fields of a circle and of an obstacle), the metadata, the nulls, and
the outline on the report's rate maps."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

import gridstats as gs
from gridstats.cli import app
from gridstats.geometry import bin_centres, free_mask, parse_geometry, polyline_distance, wall_distances

_spec = importlib.util.spec_from_file_location("_geo", Path(__file__).with_name("test_geometry.py"))
_geo = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_geo)  # the block builders (--import-mode=importlib cannot import a sibling)
square_block, circle_block = _geo.square_block, _geo.circle_block

L = 3.2
EXT = ((-L, L), (-L, L))


def _maps(n, rim=0):
    """Hand-made 32 x 32 maps over the square: a field on each wall, in a corner, a central blob, a grid, noise;
    NaN in the outer ``rim`` bins."""
    rng = np.random.default_rng(3)
    c = np.arange(n) + 0.5
    y, x = np.meshgrid(c, c, indexing="ij")
    lo, hi = rim, n - rim  # the visited region's edges (bins)
    maps = [np.exp(-(x - lo) / 1.5), np.exp(-(hi - x) / 1.5), np.exp(-(y - lo) / 1.5), np.exp(-(hi - y) / 2.5),
            np.exp(-((x - lo) ** 2 + (y - lo) ** 2) / 20), np.exp(-((x - n / 2) ** 2 + (y - n / 2) ** 2) / 18),
            np.maximum(np.cos(x / 2.2) + np.cos(y / 2.2 + 1.0), 0), rng.uniform(0, 1, (n, n)),
            np.exp(-(x - lo) / 1.5) + 0.3 * rng.uniform(0, 1, (n, n))]  # fmt: skip
    m = np.stack(maps)
    if rim:
        m[:, :rim], m[:, -rim:], m[:, :, :rim], m[:, :, -rim:] = np.nan, np.nan, np.nan, np.nan
    return m


@pytest.mark.parametrize("rim", [0, 2, 5])
def test_the_wall_path_on_a_square_gives_the_default_scores(rim):
    maps = _maps(32, rim)
    g = parse_geometry(square_block())
    default = gs.border_scores(maps)
    walls = gs.border_scores(maps, wall_distance=wall_distances(g, EXT, 32, in_bins=True))
    assert np.isfinite(default["border"]).sum() >= 7
    for k in ("border", "border_cm", "border_dm"):
        np.testing.assert_allclose(walls[k], default[k], rtol=1e-12, atol=1e-14, equal_nan=True)
    assert (default["border"][:4] > 0.5).all() and default["border"][5] < 0  # walls high, the central blob low


def _visited(g, n):
    """The bins the agent's centre reaches: in the free area and at least clearance_m from every wall face."""
    c = bin_centres(g.extent_m, n)
    faces = [np.asarray(g.boundary_m)] + [np.asarray(h) for h in g.holes_m]
    near = np.stack([polyline_distance(c, np.vstack([f, f[:1]])) for f in faces]).min(axis=0)
    return free_mask(g, g.extent_m, n) & (near >= g.clearance_m)


def test_a_field_along_one_wall_of_a_circle_scores_high_and_a_central_blob_low():
    g = parse_geometry(circle_block(L, clearance=0.41))
    n = 32
    c = bin_centres(EXT, n)
    r, angle = np.hypot(c[..., 0], c[..., 1]), np.degrees(np.arctan2(c[..., 1], c[..., 0]))
    vis = _visited(g, n)
    rim = r[vis].max()
    east = np.where((angle > 0) & (angle < 90), np.exp(-(rim - r) / 0.3), 0.0)  # along the north-east arc
    blob = np.exp(-(r**2) / (2 * 0.6**2))
    maps = np.where(vis, np.stack([east, blob]), np.nan)
    s = gs.border_scores(maps, wall_distance=wall_distances(g, EXT, n, in_bins=True))
    # 29 of the arc's 33 wall bins (the pixelated rim within one bin of where 2 % of the bins nearest the arc
    # begin): the other 4 lie just past its ends (at -6, -2, 92 and 96 degrees), as near to its end points as
    # the rim bins are to the arc
    assert s["border"][0] > 0.5 and s["border_cm"][0] == 29 / 33, s
    assert s["border"][1] < 0, s


def test_a_field_around_an_obstacle_scores_high():
    hole = [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]
    g = parse_geometry(square_block(holes=[hole], clearance=0.3))
    n = 32
    vis = _visited(g, n)
    d_obstacle = polyline_distance(bin_centres(EXT, n), hole + hole[:1])
    ring = np.exp(-(d_obstacle - 0.3) / 0.2)
    maps = np.where(vis, ring, np.nan)[None]
    s = gs.border_scores(maps, wall_distance=wall_distances(g, EXT, n, in_bins=True))
    assert s["border"][0] > 0.5 and s["border_cm"][0] == 1.0, s
    # the default path sees no wall there: the ring is in the middle of the visited region
    assert gs.border_scores(maps)["border"][0] < 0


def test_bins_outside_the_free_area_are_nan_even_when_visited_and_never_enter_a_smoothed_value(synth, rng):
    pos = rng.uniform(-L, L, (200_000, 2))  # the whole square is visited, corners included
    g = parse_geometry(circle_block(L))
    free = free_mask(g, EXT, 32)
    ix, iy = ((pos + L) / (2 * L) * 32).astype(int).clip(0, 31).T
    act = np.stack([np.where(free[iy, ix], 0.0, 100.0), np.ones(len(pos))], axis=1)  # 100 in the bins outside
    for sigma in (0.0, 2.0):
        m = gs.ratemaps(pos, act, bins=32, sigma=sigma, geometry=g)  # extent: the geometry's
        assert np.isnan(m[:, ~free]).all() and np.isfinite(m[:, free]).all()
        assert (m[0][free] == 0).all()  # smoothing never reached into the bins outside
    plain = gs.ratemaps(pos, act, bins=32, extent=EXT)
    assert np.isfinite(plain).all()


def test_score_with_a_geometry_masks_the_maps_uses_the_walls_and_records_it(synth, rng):
    pos, hd = synth.random_walk(60_000, rng)
    keep = np.hypot(pos[:, 0], pos[:, 1]) < L - 0.41  # a walk in the circle, clear of its wall
    pos, hd = pos[keep], hd[keep]
    r = np.hypot(pos[:, 0], pos[:, 1])
    ne = (pos[:, 0] > 0) & (pos[:, 1] > 0)  # along the north-east quarter arc, one wall
    act = np.stack([np.exp(-(L - 0.41 - r) / 0.3) * ne,
                    np.exp(-(r**2) / 0.7), rng.uniform(0, 1, len(r))], axis=1)  # fmt: skip
    g = parse_geometry(circle_block(L))
    t = gs.score(pos, hd, act, geometry=g)
    meta = json.loads(t.schema.metadata[b"gridstats"])["config"]
    assert meta["geometry_shape"] == "circle" and meta["geometry"] == g.to_dict() and meta["extent"] == [[-L, L], [-L, L]]
    maps = gs.ratemaps(pos, act, geometry=g)
    want = gs.border_scores(maps, wall_distance=wall_distances(g, EXT, 32, in_bins=True))
    np.testing.assert_array_equal(np.asarray(t["border"]), want["border"])
    assert t["border"][0].as_py() > 0.5 and t["class"][0].as_py() == "border"
    plain = json.loads(gs.score(pos, hd, act, extent=EXT).schema.metadata[b"gridstats"])["config"]
    assert "geometry" not in plain and "geometry_shape" not in plain  # as before geometry existed
    # the nulls must be built on the same arena
    sh = gs.shuffle_thresholds(pos, hd, act, n_shuffles=2, geometry=g)
    assert sh["settings"]["geometry"] == g.to_dict()
    gs.score(pos, hd, act, geometry=g, shuffle=sh)
    with pytest.raises(gs.GridstatsInputError, match=r"geometry 'circle' \(shuffles\) vs None"):
        gs.score(pos, hd, act, extent=EXT, shuffle=sh)
    assert gs.ScoreSettings.from_dict(sh["settings"]).geometry == g


def test_report_draws_the_outline_on_rate_maps_only_and_records_the_geometry(tmp_path, synth, rng):
    pos, hd = synth.random_walk(60_000, rng)
    keep = np.hypot(pos[:, 0], pos[:, 1]) < L - 0.41
    pos, hd = pos[keep], hd[keep]
    grids = [np.maximum(synth.hex_grid(pos[:, 0], pos[:, 1], s, 10.0), 0) for s in (1.4, 2.0)]
    r = np.hypot(pos[:, 0], pos[:, 1])
    east = np.exp(-(L - 0.41 - r) / 0.3) * ((pos[:, 0] > 0) & (pos[:, 1] < 0))  # the south-east arc
    act = np.stack([*grids, east], axis=1).astype(np.float32)
    hole = np.array([[1.2, 1.2], [1.8, 1.2], [1.8, 1.8], [1.2, 1.8]])  # an obstacle to the north-east
    block = circle_block(L)
    block["holes_m"], block["walls_m"] = [hole.tolist()], block["walls_m"] + [[*hole.tolist(), hole[0].tolist()]]
    np.savez(tmp_path / "a.npz", activations=act.reshape(1, -1, 3), positions=pos.reshape(1, -1, 2).astype(np.float32),
             headings=hd.reshape(1, -1).astype(np.float32), geometry=json.dumps(block))  # fmt: skip
    res = CliRunner().invoke(app, ["report", str(tmp_path / "a.npz"), "--out", str(tmp_path / "rep"), "--top", "3"])
    assert res.exit_code == 0, res.output
    assert "arena geometry: circle" in res.output
    rep = tmp_path / "rep"
    summary = json.loads((rep / "summary.json").read_text())
    assert summary["geometry_shape"] == "circle"
    config = json.loads(pq.read_table(rep / "scores.parquet").schema.metadata[b"gridstats"])["config"]
    assert config["geometry_shape"] == "circle" and len(config["geometry"]["holes_m"]) == 1
    page = (rep / "report.html").read_text()
    assert "arena geometry: circle, 1 holes, 5 walls" in page and "&lt;64 points&gt;" in page


def test_ratemap_grid_draws_each_polygon_closed_in_metres_and_keeps_the_extent():
    from gridstats.plots import ratemap_grid

    g = parse_geometry(square_block(holes=[[[0, 0], [1, 0], [1, 1]]]))
    outline = (g.boundary_m, *g.holes_m)
    fig = ratemap_grid(np.ones((2, 8, 8)), ["a", "b"], extent=((-4.0, 4.0), (-4.0, 4.0)), outline=outline)
    ax = fig.axes[0]
    assert len(ax.lines) == 2 and ax.get_xlim() == (-4.0, 4.0) and ax.get_ylim() == (-4.0, 4.0)
    x, y = ax.lines[1].get_data()
    assert list(x) == [0, 1, 1, 0] and list(y) == [0, 0, 1, 0]  # closed, x across and y up
    assert ax.images[0].origin == "lower"
    assert not ratemap_grid(np.ones((1, 8, 8)), ["a"], extent=((-4.0, 4.0), (-4.0, 4.0))).axes[0].lines
    with pytest.raises(gs.GridstatsInputError, match="expected an extent"):
        ratemap_grid(np.ones((1, 8, 8)), ["a"], outline=outline)


@pytest.mark.parametrize("bins", [31, 32])
def test_a_square_geometry_scores_exactly_as_no_geometry(synth, rng, bins):
    """A square (or rectangle) is its bounding box: its scores, borders included, are the standard ones, bit for
    bit, also where the wall path's divisor would differ by half a bin (an odd number of visited rows)."""
    pos, hd = synth.random_walk(40_000, rng)
    act = np.stack([np.exp(-(pos[:, 0] + L) / 0.5), np.exp(-(pos**2).sum(1) / 0.7), rng.uniform(0, 1, len(pos))], 1)
    g = parse_geometry(square_block(L))
    assert g.is_its_box and not parse_geometry(circle_block(L)).is_its_box
    with_g = gs.score(pos, hd, act, geometry=g, bins=bins)
    plain = gs.score(pos, hd, act, extent=EXT, bins=bins)
    for key in ("border", "border_cm", "border_dm", "score_60", "spatial_info"):
        np.testing.assert_array_equal(np.asarray(with_g[key]), np.asarray(plain[key]))


def test_a_few_bins_reached_once_by_a_wall_do_not_stand_for_the_wall():
    """Two stray visited bins a bin nearer one wall than the rest of the visited region: a field over them alone
    covers 2 of that wall's bins, not the whole wall (with the nearest visited bin as the wall's edge, C_M = 1)."""
    g = parse_geometry(square_block(L))
    n = 32
    vis = np.zeros((n, n), dtype=bool)
    vis[2:-2, 2:-2] = True
    vis[1, 15:17] = True  # the strays, nearer the wall at row 0
    c = np.arange(n) + 0.5
    y, x = np.meshgrid(c, c, indexing="ij")
    stray_field = np.exp(-((y - 1.5) ** 2 + (x - 16) ** 2) / 1.0)
    maps = np.where(vis, stray_field, np.nan)[None]
    s = gs.border_scores(maps, wall_distance=wall_distances(g, EXT, n, in_bins=True), min_area=0.001)
    assert s["border_cm"][0] < 0.2, s
