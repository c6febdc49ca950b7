"""Issue 17 end to end through the console scripts: a pose log imported with `trajgen import`, run through a
network trained on trajgen's own data (`slgcm-eval`, `slgcm-export`) and scored by `gridstats score`.

The logs are TUM files written here: a circle of 0.5 m radius at 0.4 m/s about (1, 0.5) m, inside the 6.4 m
training square, and one of 3.5 m radius about the origin, about half of it outside.
"""

import csv
import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pyarrow.parquet as pq
import pytest

BIN = Path(sys.executable).parent
ENV = dict(os.environ, OMP_NUM_THREADS="1")


def run(tool, *args, cwd=None, ok=True):
    p = subprocess.run([str(BIN / tool), *map(str, args)], capture_output=True, text=True, env=ENV, cwd=cwd,
                       timeout=600)
    if ok:
        assert p.returncode == 0, f"{tool} failed:\n{p.stderr[-3000:]}"
    return p


def tum_circle(path, radius, centre, speed, seconds, rate=30.0):
    """A TUM log ``t x y z qx qy qz qw`` of a counter-clockwise circle at constant speed, heading along it."""
    t = np.arange(0, seconds, 1 / rate)
    a = speed / radius * t
    x, y = centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a)
    yaw = a + np.pi / 2
    rows = np.stack([t, x, y, np.zeros_like(t), np.zeros_like(t), np.zeros_like(t), np.sin(yaw / 2),
                     np.cos(yaw / 2)], 1)
    np.savetxt(path, rows, fmt="%.9f", header="timestamp tx ty tz qx qy qz qw")
    return path


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    root = tmp_path_factory.mktemp("real")
    data = root / "sim"
    run("trajgen", "generate", "--out", data, "--backend", "kinematic", "--shards", 4, "--per-shard", 8,
        "--steps", 20, "--seed", 5, "-q")
    rundir = root / "run"
    run("slgcm-train", "experiment=smoke", f"data.root={data}", f"hydra.run.dir={rundir}", "trainer.max_steps=10",
        "callbacks.activation_snapshots.every_n_steps=0", cwd=root)
    logs = {}
    for name, radius, centre in (("inside", 0.5, (1.0, 0.5)), ("outside", 3.5, (0.0, 0.0))):
        src = tum_circle(root / f"{name}.txt", radius, centre, 0.4, 120.0)
        out = root / name
        run("trajgen", "import", src, "--kind", "tum", "--out", out, "--dt", 0.2, "--steps", 20,
            "--train-fraction", 0, "--licence", "cc0-1.0", "-q")
        logs[name] = out
    return {"root": root, "ckpt": rundir / "checkpoints" / "last.ckpt", **logs}


def _positions(root):
    xy = []
    for path in sorted((root / "eval").glob("*.parquet")):
        t = pq.read_table(path, columns=["init_pos", "target_pos"])
        xy.append(t["init_pos"].combine_chunks().flatten().to_numpy().reshape(-1, 2))
        xy.append(t["target_pos"].combine_chunks().flatten().flatten().to_numpy().reshape(-1, 2))
    return np.concatenate(xy).astype(np.float64)


def test_an_imported_log_inside_the_training_arena_evaluates_exports_and_scores(setup):
    root, ckpt, data = setup["root"], setup["ckpt"], setup["inside"]
    p = run("slgcm-eval", ckpt, "--data", data, "--out", root / "ev-in", cwd=root)
    assert "of the positions" not in p.stderr, p.stderr
    rows = list(csv.DictReader(open(root / "ev-in" / "decoding_error.csv")))
    assert len(rows) == 20 and all(np.isfinite(float(r["pos_err_cm"])) for r in rows)
    acts = root / "in.h5"
    run("slgcm-export", ckpt, "--data", data, "--out", acts, cwd=root)
    with h5py.File(acts) as f:
        assert float(f["outside_fraction"][()]) == 0.0 and b"inside.txt" in f["source"][()]
        n, units = f["activations"].shape[0], f["activations"].shape[-1]
        np.testing.assert_allclose(np.linalg.norm(f["positions"][()] - [1.0, 0.5], axis=-1), 0.5, atol=1e-4)
    assert 28 <= n <= 30  # 120 s at 0.2 s in windows of 20 steps
    run("gridstats", "score", acts, "--out", root / "in.csv", "--bins", 8, "--shuffles", 2, cwd=root)
    assert len(list(csv.DictReader(open(root / "in.csv")))) == units


def test_an_imported_log_outside_is_refused_then_allowed_with_its_fraction(setup):
    root, ckpt, data = setup["root"], setup["ckpt"], setup["outside"]
    xy = _positions(data)
    frac = float((np.abs(xy) > 3.2 + 0.01).any(axis=1).mean())
    assert 0.45 < frac < 0.6  # beyond the walls where |cos| or |sin| > 3.2/3.5: 53 % of the circle
    p = run("slgcm-eval", ckpt, "--data", data, "--out", root / "ev-out", cwd=root, ok=False)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "Traceback" not in p.stderr, p.stderr
    assert "training arena x [-3.2, 3.2] y [-3.2, 3.2] m" in p.stderr and f"({100 * frac:.2f} %)" in p.stderr
    assert "--allow-outside" in p.stderr
    p = run("slgcm-eval", ckpt, "--data", data, "--out", root / "ev-out", "--allow-outside", cwd=root)
    lines = [ln for ln in p.stderr.splitlines() if "of the positions" in ln]
    assert len(lines) == 1 and lines[0].startswith(f"slgcm-eval: warning: {100 * frac:.2f} % of the positions")
