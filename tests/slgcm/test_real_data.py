"""Issue 17, item 5: a network trained elsewhere run on imported logs (another arena, no action/cmd_ang fields).

Positions outside the training arena are refused in one line naming both extents, or allowed with
``--allow-outside`` and a warning giving the fraction outside; speeds far from the training speeds recorded in the
checkpoint give a warning; the exported file is read by gridstats (through its command line: slgcm never imports
it). The "imported" datasets are written here as the contract of issue 17 says ``trajgen import`` writes them
(``backend`` "import", ``absent_fields``, a ``source`` block, a ``geometry`` block, the arena the path's bounding
box), from the fixture writer's walks, so these tests do not depend on trajgen.
"""

from __future__ import annotations

import csv
import hashlib
import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import torch

from slgcm.data.manifest import read_manifest
from slgcm.data.shards import read_shard
from slgcm.errors import ConfigError, DataWarning
from slgcm.outputs.evaluate import evaluate
from slgcm.outputs.export import export_activations

BIN = Path(sys.executable).parent
SOURCE = {"kind": "tum", "file": "walk.txt", "sha256": "0" * 64, "licence": "cc-by-4.0"}


def _shape(manifest, name):
    return tuple(manifest.T if d == "T" else int(d) for d in manifest.fields[name]["shape"])


@pytest.fixture
def imported(parquet_table):
    def make(root, *, scale=1.0, margin=0.05):
        """Rewrite a fixture dataset as ``trajgen import`` writes one: no ``action``/``cmd_ang`` (listed in
        ``absent_fields``), ``backend`` "import", a ``source`` block, the arena the positions' bounding box plus
        ``margin`` with its geometry (schema 1). ``scale`` multiplies every position and forward speed (the path
        scaled about the origin: same headings and turns, ``scale`` times the speed), checksums rewritten."""
        root = Path(root)
        m = read_manifest(root)
        keep = [f for f in m.fields if f not in ("action", "cmd_ang")]
        lo, hi = np.full(2, np.inf), np.full(2, -np.inf)
        raw = json.loads((root / "manifest.json").read_text())
        for entry, shard in zip(raw["shards"], m.shards, strict=True):
            a = read_shard(m, shard, keep, verify=False)
            for k in ("init_pos", "target_pos", "lin_vel"):
                a[k] = (a[k] * scale).astype(np.float32)
            a["ego_vel"][..., 0] = a["lin_vel"]
            xy = np.concatenate([a["init_pos"], a["target_pos"].reshape(-1, 2)])
            lo, hi = np.minimum(lo, xy.min(0)), np.maximum(hi, xy.max(0))
            pq.write_table(parquet_table(a), shard.path, compression="zstd")
            entry["sha256"] = hashlib.sha256(shard.path.read_bytes()).hexdigest()
            entry["bytes"] = shard.path.stat().st_size
        (x0, y0), (x1, y1) = lo - margin, hi + margin
        box = [[float(x0), float(y0)], [float(x1), float(y0)], [float(x1), float(y1)], [float(x0), float(y1)]]
        raw.update(backend="import", source=SOURCE, absent_fields=["action", "cmd_ang"],
                   fields={k: raw["fields"][k] for k in keep},
                   arena={"side_m": float(max(x1 - x0, y1 - y0)), "xmin": float(x0), "xmax": float(x1),
                          "ymin": float(y0), "ymax": float(y1)},
                   geometry={"version": 1, "shape": "rectangle", "extent_m": [[float(x0), float(x1)], [float(y0), float(y1)]],
                             "boundary_m": box, "holes_m": [], "walls_m": [[box[i], box[(i + 1) % 4]] for i in range(4)],
                             "clearance_m": 0.0})
        (root / "manifest.json").write_text(json.dumps(raw, indent=1))
        return root

    return make


def positions(root, split="eval"):
    m = read_manifest(root)
    out = []
    for s in m.split_shards(split):
        a = read_shard(m, s, ("init_pos", "target_pos"))
        out.append(np.concatenate([a["init_pos"], a["target_pos"].reshape(-1, 2)]))
    return np.concatenate(out).astype(np.float64)


def run(prog, *args, cwd):
    return subprocess.run([str(BIN / prog), *map(str, args)], capture_output=True, text=True, cwd=cwd)


def data_warnings(fn, *args, **kw):
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        result = fn(*args, **kw)
    return result, [str(w.message) for w in seen if issubclass(w.category, DataWarning)]


# --- another arena: inside accepted, outside refused or allowed ------------------------------------------------------

def test_an_imported_dataset_without_action_evaluates_exports_and_scores(imported, trained, make_dataset, tmp_path):
    """Walks over a 1.2 m square, imported: another arena ([-0.64, 0.64]²) whose positions lie in the 2 m training
    square. No action/cmd_ang fields, the manifest's new keys read; the export records the source and 0 outside,
    and gridstats scores it from the file."""
    root = imported(make_dataset("walk", side=1.2))
    m = read_manifest(root)
    assert "action" not in m.fields and m.raw["absent_fields"] == ["action", "cmd_ang"]
    assert m.extent[0, 1] < 0.65  # another arena than the training [-1, 1]²
    result, seen = data_warnings(evaluate, trained, root)
    assert result.n == 16 and seen == [] and np.isfinite(result.pos_err_cm).all()
    out, seen = data_warnings(export_activations, trained, root, tmp_path / "acts.h5")
    assert seen == []
    import h5py

    with h5py.File(out) as f:
        assert float(f["outside_fraction"][()]) == 0.0
        assert json.loads(f["source"][()].decode()) == SOURCE
        np.testing.assert_allclose(f["extent"][()], m.extent)  # the data's arena: the ratemaps' frame
        n_units = f["activations"].shape[-1]
        target = read_shard(m, m.split_shards("eval")[0], ("target_pos",))["target_pos"]
        np.testing.assert_array_equal(f["positions"][()], target)
    # gridstats reads the file on its own (its command line; slgcm does not import it)
    p = run("gridstats", "score", out, "--out", tmp_path / "scores.csv", "--bins", "8", "--shuffles", "2",
            cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    with open(tmp_path / "scores.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == n_units and sum(np.isfinite(float(r["score_60"])) for r in rows) > n_units // 2
    # and on the command line, no warning line
    p = run("slgcm-eval", trained, "--data", root, "--out", tmp_path / "ev", cwd=tmp_path)
    assert p.returncode == 0 and "warning" not in p.stderr, p.stderr


def test_positions_outside_are_one_line_naming_both_extents_or_allowed_with_their_fraction(imported, trained, make_dataset,
                                                                                              tmp_path):
    """Walks over a 3 m square, imported: many positions beyond the 2 m training square."""
    root = imported(make_dataset("big", side=3.0))
    xy = positions(root)
    outside = float((np.abs(xy) > 1.0 + 0.01).any(axis=1).mean())
    assert 0.2 < outside < 0.9
    lo, hi = xy.min(0), xy.max(0)
    span = f"x [{lo[0]:.4g}, {hi[0]:.4g}] y [{lo[1]:.4g}, {hi[1]:.4g}] m"
    for prog, extra in (("slgcm-eval", ["--out", tmp_path / "ev"]), ("slgcm-export", ["--out", tmp_path / "a.h5"])):
        p = run(prog, trained, "--data", root, *extra, cwd=tmp_path)
        assert p.returncode == 2 and "Traceback" not in p.stderr and p.stderr.strip().count("\n") == 0, p.stderr
        assert p.stderr.startswith(f"{prog}: error: expected positions inside the network's training arena "
                                   "x [-1, 1] y [-1, 1] m (rectangle of 4 vertices)"), p.stderr
        assert f"the data spanning {span}" in p.stderr and "--allow-outside" in p.stderr, p.stderr
        assert f"({100 * outside:.2f} %)" in p.stderr, p.stderr
    assert not (tmp_path / "ev").exists() and not list(tmp_path.glob("*.h5")) and not list(tmp_path.glob(".*tmp*"))
    # --allow-outside: it runs, with one warning line giving the fraction outside
    for prog, extra in (("slgcm-eval", ["--out", tmp_path / "ev"]), ("slgcm-export", ["--out", tmp_path / "a.h5"])):
        p = run(prog, trained, "--data", root, "--allow-outside", *extra, cwd=tmp_path)
        assert p.returncode == 0, p.stderr
        lines = [ln for ln in p.stderr.splitlines() if ln.startswith(f"{prog}: warning:")]
        assert len(lines) == 1 and lines[0].startswith(f"{prog}: warning: {100 * outside:.2f} % of the positions ("), \
            p.stderr
        assert "lie outside the network's training arena x [-1, 1] y [-1, 1] m" in lines[0]
    import h5py

    with h5py.File(tmp_path / "a.h5") as f:
        assert float(f["outside_fraction"][()]) == pytest.approx(outside, abs=1e-12)
        decoded = f["decoded_positions"][()]
    # the place cells cover the training square only: every decoded position lies inside it
    assert np.abs(decoded).max() <= 1.0
    with pytest.raises(ConfigError, match="allow_outside=True"):
        evaluate(trained, root)
    assert (tmp_path / "ev" / "decoding_error.csv").is_file()


def test_a_few_positions_just_past_the_training_wall_are_within_the_tolerance(imported, trained, make_dataset, tmp_path):
    """Walks to ±0.98 m scaled by 1.03: up to 1.009 m, within the 1 cm tolerance of the 1 m walls."""
    root = imported(make_dataset("edge"), scale=1.03)
    assert 1.0 < np.abs(positions(root)).max() <= 1.01
    result, seen = data_warnings(evaluate, trained, root)
    assert result.n == 16 and seen == []


# --- speeds ------------------------------------------------------------------------------------------------------

def test_the_checkpoint_records_the_training_speeds(trained, dataset_parquet):
    rec = torch.load(trained, map_location="cpu", weights_only=False)["slgcm"]["config"]["dataset"]["speeds"]
    m = read_manifest(dataset_parquet)
    ego = np.concatenate([read_shard(m, s, ("ego_vel",))["ego_vel"] for s in m.split_shards("train")])
    v = np.abs(ego[..., 0].astype(np.float64)).ravel()
    w = (np.abs(np.arctan2(ego[..., 1].astype(np.float64), ego[..., 2])) / m.dt).ravel()
    assert rec["n_steps"] == v.size == 2 * 16 * 20 and rec["velocity_field"] == "ego_vel"  # both shards sampled
    assert rec["lin_vel_abs"] == {"p01": np.percentile(v, 1), "p50": np.median(v), "p99": np.percentile(v, 99),
                                  "max": v.max()}
    assert rec["ang_vel_abs"]["max"] == w.max() and rec["ang_vel_abs"]["p50"] == np.median(w)
    assert 0.4 < rec["lin_vel_abs"]["p50"] < 0.6  # the fixture walks' 0.5 m/s


def test_doubled_speeds_warn_and_the_training_data_do_not(imported, trained, dataset_parquet, make_dataset, tmp_path):
    """Walks over a 1 m square scaled by 2 (inside the 2 m training square): twice the speed, the same turns."""
    result, seen = data_warnings(evaluate, trained, dataset_parquet)
    assert seen == []
    fast = imported(make_dataset("fast", side=1.0), scale=2.0)
    rec = torch.load(trained, map_location="cpu", weights_only=False)["slgcm"]["config"]["dataset"]["speeds"]
    m = read_manifest(fast)
    ego = np.concatenate([read_shard(m, s, ("ego_vel",))["ego_vel"] for s in m.split_shards("eval")])
    above = float((np.abs(ego[..., 0].astype(np.float64)) > 1.2 * rec["lin_vel_abs"]["max"]).mean())
    assert above > 0.05
    _, seen = data_warnings(evaluate, trained, fast)
    assert len(seen) == 1 and seen[0].startswith("speeds outside the training distribution: ")
    assert f"{100 * above:.1f} % of the steps exceed 1.2× the training maximum |lin_vel|" in seen[0], seen[0]
    assert "|ang_vel|" not in seen[0]  # the turns are the training ones
    p = run("slgcm-export", trained, "--data", fast, "--out", tmp_path / "a.npz", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert [ln for ln in p.stderr.splitlines() if "warning" in ln] == [f"slgcm-export: warning: {seen[0]}"]
    # a checkpoint from before the record: no warning, no error
    old = torch.load(trained, map_location="cpu", weights_only=False)
    del old["slgcm"]["config"]["dataset"]["speeds"]
    torch.save(old, tmp_path / "old.ckpt")
    result, seen = data_warnings(evaluate, tmp_path / "old.ckpt", fast)
    assert seen == [] and result.n == 16


def test_speed_warning_rules():
    from slgcm.data.speeds import speed_warning, summarise

    rng = np.random.default_rng(0)
    v, w = rng.uniform(0.1, 0.5, 10_000), rng.uniform(0.0, 1.0, 10_000)
    rec = summarise(v, w)
    assert speed_warning(rec, v, w) is None and speed_warning(None, 3 * v, w) is None
    # 0.5 % of the steps far above the maximum: below the 1 % rule, the medians unchanged
    v2 = v.copy()
    v2[:50] = 5.0
    assert speed_warning(rec, v2, w) is None
    v2[:200] = 5.0
    assert "2.0 % of the steps exceed 1.2× the training maximum |lin_vel| 0.5 m/s" in speed_warning(rec, v2, w)
    # a third of the median speed, under the maximum: the median rule
    msg = speed_warning(rec, v / 3, w)
    assert "the median |lin_vel|" in msg and "0.33× the training median" in msg and "exceed" not in msg
    assert "the median |ang_vel|" in speed_warning(rec, v, 2.5 * w)


def test_difference_of_softmaxes_code_far_outside_is_the_nearest_cell():
    """KITTI with --allow-outside put positions 300 m from a 6.4 m arena: centre and surround then both pick the
    nearest cell, their difference vanished and the code was 0/0 (NaN activations). It is now the centre's
    softmax there, and unchanged, bit for bit, inside the arena."""
    from slgcm.model.cells import PlaceCells

    place = PlaceCells(512, 0.3, [[-3.2, 3.2], [-3.2, 3.2]], seed=0, targets="dos", sigma_ref_side_m=6.4)
    far = torch.tensor([[288.9, 124.7], [-40.0, 3.0], [0.0, -500.0]])
    code = place.code(far)
    assert torch.isfinite(code).all() and torch.allclose(code.sum(-1), torch.ones(3))
    # the KITTI position: the nearest cell alone (farther ones are floored at e^-60 of it)
    nearest = torch.cdist(far[:1], place.centres.float()).argmin()
    assert code[0].argmax() == nearest and code[0, nearest] > 1 - 1e-6
    inside = torch.rand(1000, 2) * 6.4 - 3.2
    a = place._log_gauss(inside)
    raw = place._centre_minus_surround(a)
    assert torch.equal(place.code(inside), raw / raw.sum(-1, keepdim=True))
