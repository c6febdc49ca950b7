"""The arena in the CLI and the files: --arena, --arena-size, --arena-file, the manifest's geometry block, the
coverage over free bins, the card's picture, and bad arenas refused before anything is written."""

import json
import subprocess
import sys
import zlib

import numpy as np
import pytest

from trajgen.arena import ArenaGeometry
from trajgen.config import EnvConfig, from_dict
from trajgen.dataset import load_manifest
from trajgen.dataset.shards import read_shard

CLI = [sys.executable, "-m", "trajgen"]
SMALL = ["--backend", "kinematic", "--shards", "2", "--per-shard", "40", "--steps", "30", "-q"]
ARENA_YAML = """\
# an L-shaped room with a wall built against its south side and a pillar
shape: polygon
vertices: [[-3, -3], [3, -3], [3, 3], [0, 3], [0, 0], [-3, 0]]
walls:
  - {start: [1.5, -3], end: [1.5, -1.0], thickness_m: 0.1}
obstacles:
  - {kind: cylinder, centre: [-1.5, -1.5], radius_m: 0.3}
"""


def run(*args):
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, timeout=300)


def png_pixels(path):
    """Decode trajgen's own PNG (8-bit RGB, filter 0 on every row) back to an (h, w, 3) array."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    w, h = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    start = data.index(b"IDAT") + 4
    size = int.from_bytes(data[start - 8 : start - 4], "big")
    raw = np.frombuffer(zlib.decompress(data[start : start + size]), dtype=np.uint8).reshape(h, 3 * w + 1)
    assert (raw[:, 0] == 0).all()
    return raw[:, 1:].reshape(h, w, 3)


def test_an_arena_file_reaches_the_manifest_the_card_and_the_shards(tmp_path):
    arena = tmp_path / "arena.yaml"
    arena.write_text(ARENA_YAML)
    out = tmp_path / "ds"
    p = run("generate", "--out", out, *SMALL, "--arena-file", arena, "--start-region", "free")
    assert p.returncode == 0, p.stderr
    m = load_manifest(out)
    g = m["geometry"]
    assert m["schema_version"] == 2  # a reader that knows only the bounding box must refuse this arena
    assert g["version"] == 1 and g["shape"] == "polygon" and g["extent_m"] == [[-3, 3], [-3, 3]]
    assert len(g["boundary_m"]) == 6 and len(g["holes_m"]) == 2 and len(g["walls_m"]) == 6 + 2
    assert m["arena"] == {"side_m": 6, "xmin": -3, "xmax": 3, "ymin": -3, "ymax": 3}
    # the block is the geometry the trajectories were driven in: every position is free, at the half-width
    cfg = from_dict(EnvConfig, m["config"]["env"])
    geometry = ArenaGeometry.of(cfg)
    assert g == json.loads(json.dumps(geometry.to_json()))
    pos = np.concatenate([read_shard(out / s["path"], ["target_pos"])["target_pos"].reshape(-1, 2) for s in m["shards"]])
    z = pos[:, 0].astype(np.float64) + 1j * pos[:, 1]
    assert geometry.clearance(z).min() >= cfg.robot.half_width_m - 1e-6
    # the coverage counts only the bins no wall cuts, and all samples fall in the grid's bins
    cov = m["coverage"]
    free = np.array(cov["free_xy"], dtype=bool)
    assert cov["free_bins"] == free.sum() < 16 * 16 and np.array(cov["counts_xy"]).sum() == len(pos)
    assert np.array(cov["counts_xy"])[:4, -4:].sum() == 0  # the missing quarter of the L
    card = (out / "README.md").read_text()
    assert "a walled polygon of 6 corners with 1 inner wall and 1 obstacle" in card and "(arena.png)" in card
    img = png_pixels(out / "arena.png")
    assert img.shape == (480, 480, 3)
    assert (img[:100, :100] == 255).all()  # the missing quarter (top left) is outside the arena: background
    info = run("info", out).stdout
    assert "a walled polygon of 6 corners" in info and "free bins" in info


def test_arena_and_arena_size_options(tmp_path):
    out = tmp_path / "circle"
    assert run("generate", "--out", out, *SMALL, "--arena", "circle", "--arena-size", "5").returncode == 0
    m = load_manifest(out)
    assert m["config"]["env"]["arena"]["shape"] == "circle" and m["arena"]["xmax"] == 2.5 and m["schema_version"] == 2
    import pyarrow.parquet as pq

    assert pq.read_schema(out / m["shards"][0]["path"]).metadata[b"trajgen.schema_version"] == b"2"
    assert len(m["geometry"]["boundary_m"]) == 64 and len(m["geometry"]["walls_m"]) == 4
    out = tmp_path / "rect"
    assert run("generate", "--out", out, *SMALL, "--arena", "rectangle", "--arena-size", "8x4").returncode == 0
    m = load_manifest(out)
    assert m["arena"] == {"side_m": 8, "xmin": -4, "xmax": 4, "ymin": -2, "ymax": 2} and m["schema_version"] == 1


@pytest.mark.parametrize(
    ("file_text", "options", "message"),
    [
        ("shape: polygon\nvertices: [[0, 0], [2, 2], [2, 0], [0, 2]]\n", [], "expected a simple polygon"),
        ("obstacles: [{centre: [3.3, 0]}]\n", [], "expected it wholly inside the square arena"),
        ("obstacles: [{kind: cylinder, centre: [0, 0], radius_m: 1.2}]\n", [], "start region: the central"),
        ("side_m: 0.9\n", [], "too small for the robot"),
        ("shape: [\n", [], "is not valid YAML or JSON"),
        ("- 1\n", [], "expected a mapping of arena fields"),
        ("shap: circle\n", [], "unknown config key(s) env.arena.shap"),
        (None, ["--arena", "circle", "--arena-size", "2x3"], "--arena-size: expected the diameter"),
        (None, ["--arena", "rectangle", "--arena-size", "3"], "--arena-size: expected WIDTHxHEIGHT"),
        (None, ["--arena", "polygon", "--arena-size", "3"], "a polygon's size is its vertices"),
        (None, ["--arena", "hexagon"], "expected square, rectangle, circle or polygon"),
        (None, ["--start-region", "edge"], "start_region: expected 'centre' or 'free'"),
    ],
)
def test_a_bad_arena_is_one_line_exit_2_and_nothing_written(tmp_path, file_text, options, message):
    if file_text is not None:
        (tmp_path / "arena.yaml").write_text(file_text)
        options = ["--arena-file", tmp_path / "arena.yaml", *options]
    out = tmp_path / "ds"
    p = run("generate", "--out", out, *SMALL, *options)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and message in p.stderr, p.stderr
    assert "Traceback" not in p.stderr and not out.exists()
