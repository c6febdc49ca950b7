"""The three packages chained through their files only: trajgen → dataset → slgcm → activations → gridstats.

Each stage is the console script a user would run, so these tests check the written contracts
(datasets/FORMAT.md, docs/activations.md) with real output of the writer, not with fixtures.
"""

import json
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


def run(tool, *args, cwd=None):
    p = subprocess.run([str(BIN / tool), *map(str, args)], capture_output=True, text=True, env=ENV, cwd=cwd, timeout=600)
    assert p.returncode == 0, f"{tool} failed:\n{p.stderr[-3000:]}"
    return p


# The HDF5 chain runs in a circle of the square's side, so that the arena geometry crosses all three packages.
ARENA = {"parquet": [], "hdf5": ["--arena", "circle", "--arena-size", "6.4", "--start-region", "free"]}


@pytest.fixture(scope="module", params=["parquet", "hdf5"])
def chain(request, tmp_path_factory):
    fmt = request.param
    root = tmp_path_factory.mktemp(f"chain-{fmt}")
    data = root / "data"
    # physics for the train split's realism, small enough for a test: 4 shards × 4 trajectories × 20 steps
    run("trajgen", "generate", "--out", data, "--backend", "physics", "--format", fmt, "--shards", 4,
        "--per-shard", 4, "--steps", 20, "--seed", 3, "-q", *ARENA[fmt])
    rundir = root / "run"
    run("slgcm-train", "experiment=smoke", f"data.root={data}", f"hydra.run.dir={rundir}", "trainer.max_steps=10",
        "callbacks.activation_snapshots.every_n_steps=0", cwd=root)
    acts = root / "acts.h5"
    run("slgcm-export", rundir / "checkpoints" / "last.ckpt", "--data", data, "--split", "eval", "--out", acts)
    scores = root / "scores.parquet"
    run("gridstats", "score", acts, "--out", scores, cwd=root)
    return {"data": data, "acts": acts, "scores": scores, "fmt": fmt}


def test_export_carries_the_datasets_ground_truth(chain):
    manifest = json.loads((chain["data"] / "manifest.json").read_text())
    eval_shard = next(s for s in manifest["shards"] if s["split"] == "eval")
    path = chain["data"] / eval_shard["path"]
    if chain["fmt"] == "parquet":
        t = pq.read_table(path, columns=["target_pos", "target_hd"])
        pos = t["target_pos"].combine_chunks().flatten().flatten().to_numpy().reshape(len(t), 20, 2)
        hd = t["target_hd"].combine_chunks().flatten().to_numpy().reshape(len(t), 20)
    else:
        with h5py.File(path) as f:
            pos, hd = f["target_pos"][()], f["target_hd"][()]
    with h5py.File(chain["acts"]) as f:
        assert f["activations"].shape == (4, 20, 32)  # the smoke preset's 32-unit linear layer
        np.testing.assert_array_equal(f["positions"][()], pos)
        np.testing.assert_array_equal(f["headings"][()], hd)
        np.testing.assert_allclose(f["extent"][()], [[-3.2, 3.2], [-3.2, 3.2]])  # the circle's box is the square
        assert json.loads(f["config"][()].decode())["seed"] == 0


def test_the_arena_geometry_travels_from_the_dataset_to_the_scores(chain):
    """trajgen's geometry block reaches the activations file unchanged; the place cells fill its free area; the
    score table records it (a circle for the HDF5 chain, the square for the Parquet one)."""
    manifest = json.loads((chain["data"] / "manifest.json").read_text())
    circle = chain["fmt"] == "hdf5"
    assert manifest["geometry"]["shape"] == ("circle" if circle else "square")
    assert manifest["schema_version"] == (2 if circle else 1)
    with h5py.File(chain["acts"]) as f:
        assert json.loads(f["geometry"][()].decode()) == manifest["geometry"]
        centres = f["place_cell_centres"][()]
    r = np.hypot(centres[:, 0], centres[:, 1])
    if circle:  # inside the 64-gon around the 3.2 m circle, and some near its rim (not squeezed to the centre)
        assert r.max() < 3.2 / np.cos(np.pi / 64) and np.mean(r > 2.5) > 0.2
    else:  # the square's corners are filled too
        assert r.max() > 3.2
    meta = json.loads(pq.read_schema(chain["scores"]).metadata[b"gridstats"])["config"]
    assert meta["geometry_shape"] == manifest["geometry"]["shape"]


def test_gridstats_scores_every_exported_unit(chain):
    table = pq.read_table(chain["scores"])
    assert table.num_rows == 32
    for column in ("score_60", "score_90", "spacing", "orientation", "border", "mvl", "spatial_info", "class"):
        assert column in table.column_names
    classes = set(table["class"].to_pylist())
    assert classes <= {"grid", "border", "head-direction", "none"}
    assert table["unit"].to_pylist() == list(range(32))
