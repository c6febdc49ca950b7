"""slgcm-export keys, shapes and values in the three formats; slgcm-eval tables, also on longer trajectories."""

import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import torch

from slgcm.data.datamodule import TrajectoryDataModule
from slgcm.data.manifest import read_manifest
from slgcm.errors import CheckpointError
from slgcm.outputs.evaluate import evaluate
from slgcm.outputs.export import export_activations
from slgcm.training.build import load_checkpoint

BIN = Path(sys.executable).parent
PER_STEP = {"activations": 32, "lstm": 16, "positions": 2, "decoded_positions": 2}


def _read(path):
    if path.suffix == ".h5":
        with h5py.File(path) as f:
            d = {k: f[k][()] for k in f}
        d["config"] = d["config"].decode() if isinstance(d["config"], bytes) else d["config"]
        return d
    if path.suffix == ".npz":
        with np.load(path) as z:
            d = {k: z[k] for k in z.files}
        d["config"] = str(d["config"])
        return d
    t = pq.read_table(path)
    n, meta = len(t), {k.decode(): v.decode() for k, v in t.schema.metadata.items()}
    d = {}
    for name in t.column_names:
        col = t.column(name).combine_chunks()
        while pa.types.is_fixed_size_list(col.type):
            col = col.flatten()
        d[name] = col.to_numpy(zero_copy_only=False).reshape(n, *([-1] if name not in ("traj_id", "init_headings") else []))
    d["config"] = meta["config"]
    d["extent"] = np.array(json.loads(meta["extent"]))
    d["seed"] = int(meta["seed"])
    return d


@pytest.mark.parametrize("suffix", [".h5", ".npz", ".parquet"])
def test_export_keys_shapes_and_values(trained, dataset_parquet, tmp_path, suffix):
    out = export_activations(trained, dataset_parquet, tmp_path / f"acts{suffix}", batch_size=5)
    assert out.is_file() and not list(tmp_path.glob(".*tmp*"))
    d = _read(out)
    n, T = 16, 20
    if suffix == ".parquet":
        for k, u in PER_STEP.items():
            d[k] = d[k].reshape(n, T, u)
        for k in ("headings", "decoded_headings"):
            d[k] = d[k].reshape(n, T)
    for k, u in PER_STEP.items():
        assert d[k].shape == (n, T, u), k
    assert d["headings"].shape == d["decoded_headings"].shape == (n, T)
    eval_data = TrajectoryDataModule(str(dataset_parquet)).load_split("eval")
    np.testing.assert_array_equal(d["positions"], eval_data["target_pos"])
    np.testing.assert_array_equal(d["headings"], eval_data["target_hd"])
    np.testing.assert_array_equal(d["extent"], [[-1.0, 1.0], [-1.0, 1.0]])
    assert json.loads(d["config"])["seed"] == 7 and int(d["seed"]) == 7
    # Independent check: the linear layer has no bias, so activations = lstm @ W^T.
    w = torch.load(trained, weights_only=False)["state_dict"]["net.bottleneck.weight"].numpy()
    np.testing.assert_allclose(d["activations"], d["lstm"] @ w.T, atol=1e-5)
    assert np.all(np.abs(d["decoded_positions"]) <= 1.0) and np.all(np.abs(d["decoded_headings"]) <= math.pi)
    if suffix != ".parquet":
        state = torch.load(trained, weights_only=False)["state_dict"]
        np.testing.assert_allclose(d["place_cell_centres"], state["place.centres"].numpy())
        np.testing.assert_allclose(d["hd_directions"], state["hd.directions"].numpy())
        np.testing.assert_array_equal(d["traj_id"], np.arange(32, 48))


def test_export_is_independent_of_the_block_size(trained, dataset_parquet, tmp_path):
    a = _read(export_activations(trained, dataset_parquet, tmp_path / "a.h5", batch_size=3))
    b = _read(export_activations(trained, dataset_parquet, tmp_path / "b.h5", batch_size=500))
    np.testing.assert_allclose(a["activations"], b["activations"], atol=1e-6)
    c = _read(export_activations(trained, dataset_parquet, tmp_path / "c.h5", max_trajectories=5))
    assert c["activations"].shape[0] == 5


def test_eval_matches_the_export_and_flags_longer_trajectories(trained, make_dataset, tmp_path):
    longer = make_dataset("long", T=40, per_shard=8)
    res = evaluate(trained, longer)
    assert res.trained_T == 20 and len(res.pos_err_cm) == 40 and res.n == 8
    d = _read(export_activations(trained, longer, tmp_path / "l.npz"))
    err = np.linalg.norm(d["decoded_positions"] - d["positions"], axis=-1).mean(0) * 100
    np.testing.assert_allclose(res.pos_err_cm, err, rtol=1e-5)
    s = res.summary()
    assert set(s) == {"pos_err_cm", "hd_err_deg", "pos_err_cm_beyond", "hd_err_deg_beyond"}
    assert s["pos_err_cm"] == pytest.approx(err[:20].mean(), rel=1e-5)


def test_cli_export_and_eval(trained, dataset_h5, tmp_path):
    env = dict(os.environ, OMP_NUM_THREADS="1")
    p = subprocess.run([str(BIN / "slgcm-export"), str(trained), "--data", str(dataset_h5), "--split", "eval",
                        "--out", str(tmp_path / "acts.h5")], capture_output=True, text=True, env=env)
    assert p.returncode == 0, p.stderr
    with h5py.File(tmp_path / "acts.h5") as f:
        assert f["activations"].shape == (16, 20, 32)
    p = subprocess.run([str(BIN / "slgcm-eval"), str(trained), "--data", str(dataset_h5), "--out",
                        str(tmp_path / "ev")], capture_output=True, text=True, env=env)
    assert p.returncode == 0, p.stderr
    rows = list(csv.DictReader(open(tmp_path / "ev" / "decoding_error.csv")))
    assert len(rows) == 20 and rows[0]["beyond_training"] == "0"
    assert "pos_err_cm:" in p.stdout
    # the checkpoint sits in a run directory with csv/metrics.csv: its training curves are drawn beside
    assert (tmp_path / "ev" / "training_curves.png").read_bytes()[:4] == b"\x89PNG"
    assert "training curves:" in p.stdout


def test_cli_step_function_beside_an_export_steps_as_the_export(trained, dataset_parquet, tmp_path):
    """--step-function with --data writes both; stepping the TorchScript module over an eval trajectory's
    velocities gives the exported activations and decoded poses (docs/step-function.md)."""
    p = subprocess.run([str(BIN / "slgcm-export"), str(trained), "--data", str(dataset_parquet), "--out",
                        str(tmp_path / "acts.npz"), "--step-function", str(tmp_path / "step.pt")],
                       capture_output=True, text=True, env=dict(os.environ, OMP_NUM_THREADS="1"))
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == [str(tmp_path / "step.pt"), str(tmp_path / "acts.npz")]
    acts = _read(tmp_path / "acts.npz")
    extra = {"meta.json": ""}
    step = torch.jit.load(str(tmp_path / "step.pt"), _extra_files=extra)
    meta = json.loads(extra["meta.json"])
    assert (meta["format"], meta["version"], meta["velocity_input"], meta["dt"]) == (
        "slgcm-step-function", 1, "egocentric", 0.1)
    np.testing.assert_allclose(meta["place_cell_centres"], acts["place_cell_centres"], rtol=0, atol=1e-7)
    np.testing.assert_allclose(meta["hd_directions"], acts["hd_directions"], rtol=0, atol=1e-7)
    manifest = read_manifest(dataset_parquet)
    from slgcm.outputs.export import iter_split

    block = next(iter_split(manifest, "eval", block_rows=2, max_trajectories=2))
    for i in range(2):
        h, c = step.initial_state(torch.as_tensor(block["init_pos"][i : i + 1]),
                                  torch.as_tensor(block["init_hd"][i : i + 1]))
        for t, x in enumerate(block["ego_vel"][i]):
            h, c, g, pos, hd = step.step(h, c, torch.as_tensor(x[None]))
            np.testing.assert_allclose(g[0].numpy(), acts["activations"][i, t], rtol=0, atol=1e-6)
            np.testing.assert_allclose(pos[0].numpy(), acts["decoded_positions"][i, t], rtol=0, atol=1e-6)
            assert abs(math.remainder(float(hd[0]) - float(acts["decoded_headings"][i, t]), 2 * math.pi)) < 1e-5


@pytest.mark.parametrize("args,msg", [
    (["missing.ckpt", "--data", "."], "expected a checkpoint file"),
    (["{ckpt}", "--data", "{tmp}/nodata"], "expected a dataset directory"),
    (["{ckpt}", "--data", "{data}", "--out", "{tmp}/acts.txt"], "expected an output ending in"),
    (["{ckpt}", "--data", "{data}", "--split", "test"], "expected split 'test'"),
    (["{ckpt}", "--data", "{data}", "--target-null", "{tmp}/n.h5", "--null-seed", "-1"], "--null-seed"),
])
def test_cli_bad_input_one_line(trained, dataset_parquet, tmp_path, args, msg):
    args = [a.format(ckpt=trained, tmp=tmp_path, data=dataset_parquet) for a in args]
    p = subprocess.run([str(BIN / "slgcm-export"), *args], capture_output=True, text=True, cwd=tmp_path)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr
    assert p.stderr.strip().count("\n") == 0 and msg in p.stderr


@pytest.mark.parametrize("prog", ["slgcm-export", "slgcm-eval"])
def test_help_states_the_exit_status(prog):
    """The epilog was set on the app, which a one-command typer app does not show."""
    p = subprocess.run([str(BIN / prog), "--help"], capture_output=True, text=True, env=dict(os.environ, COLUMNS="200"))
    text = " ".join(p.stdout.split())
    assert p.returncode == 0 and "Exit status: 0 done; 1 failure at run time" in text and "2 invalid input" in text


def test_cli_unwritable_location_is_a_runtime_failure(trained, dataset_parquet, tmp_path):
    """Creating files under /proc fails even for root: it used to end in an h5py traceback; now one line, status 1
    (the input is fine; the place is not), and for HDF5 the free-space check speaks before h5py is involved."""
    for out, msg in (("/proc/acts.h5", "MB free to write /proc/acts.h5, got 0.0 MB on the filesystem at /proc"),
                     ("/proc/acts.parquet", "expected a writable location for /proc/acts.parquet")):
        p = subprocess.run([str(BIN / "slgcm-export"), str(trained), "--data", str(dataset_parquet), "--out", out],
                           capture_output=True, text=True, cwd=tmp_path)
        assert p.returncode == 1 and "Traceback" not in p.stderr
        assert p.stderr.strip().count("\n") == 0 and msg in p.stderr, p.stderr


def test_not_a_checkpoint(tmp_path):
    bad = tmp_path / "x.ckpt"
    torch.save({"state_dict": {}}, bad)
    with pytest.raises(CheckpointError, match="slgcm"):
        load_checkpoint(bad)


def test_loaded_network_reproduces_the_manifest_arena(trained, dataset_parquet):
    loaded = load_checkpoint(trained)
    np.testing.assert_allclose(loaded.place.extent.numpy(), read_manifest(dataset_parquet).extent)
    assert loaded.seed == 7 and loaded.global_step == 20 and not loaded.net.training


@pytest.mark.parametrize("fmt", ["parquet", "h5"])
def test_cli_damaged_shard_one_line(trained, make_dataset, tmp_path, fmt):
    """A shard that is not Parquet/HDF5 (e.g. truncated by a copy) is bad input, not a pyarrow/h5py traceback: its
    checksum says so first, and with --no-verify the reader does."""
    from slgcm.errors import DatasetError

    root = make_dataset("damaged", fmt=fmt)
    shard = read_manifest(root).split_shards("eval")[0].path
    shard.write_bytes(b"not a shard" * 100)
    for verify, msg in ((True, "expected sha256"), (False, "expected a readable shard")):
        for run, args in ((export_activations, (trained, root, tmp_path / "a.h5")), (evaluate, (trained, root))):
            with pytest.raises(DatasetError, match=msg) as err:
                run(*args, verify=verify)
            assert shard.name in str(err.value)
    assert [f.name for f in tmp_path.iterdir()] == ["damaged"]  # nothing written beside the dataset
    # through the tools, each check once per format (every tool start costs seconds): one line, exit status 2
    prog, extra, verify, msg = {
        "parquet": ("slgcm-export", ["--out", str(tmp_path / "a.h5")], [], "expected sha256"),
        "h5": ("slgcm-eval", ["--out", str(tmp_path)], ["--no-verify"], "expected a readable shard"),
    }[fmt]
    p = subprocess.run([str(BIN / prog), str(trained), "--data", str(root), *extra, *verify],
                       capture_output=True, text=True, cwd=tmp_path)
    assert p.returncode == 2, p.stderr
    assert "Traceback" not in p.stderr and p.stderr.strip().count("\n") == 0, p.stderr
    assert msg in p.stderr and shard.name in p.stderr


@pytest.mark.parametrize("kw,msg", [(dict(dt=0.05), "training step dt"),
                                    (dict(side=3.0), "expected positions inside the network's training arena")])
def test_export_and_eval_refuse_another_dt_or_positions_outside(trained, make_dataset, tmp_path, kw, msg):
    """The smoke network was trained at dt 0.1 s in a 2 m box: data at another dt, or walks over a 3 m box, would
    decode silently wrong (issue 17: another arena is refused only where its positions leave the training one)."""
    from slgcm.errors import ConfigError

    other = make_dataset("other", **kw)
    with pytest.raises(ConfigError, match=msg):
        export_activations(trained, other, tmp_path / "x.h5")
    with pytest.raises(ConfigError, match=msg):
        evaluate(trained, other)
    assert not list(tmp_path.glob("*.h5")) and not list(tmp_path.glob(".*tmp*"))


def test_target_null_is_a_random_mixture_of_the_place_code(trained, dataset_parquet, tmp_path):
    """--target-null: each null unit is Σ_i w_iu · target_i(x) at the exported positions; checked against the
    Gaussian-mixture posterior computed here in float64 from the stored centres and width."""
    from slgcm.outputs.export import mixture_weights

    acts = export_activations(trained, dataset_parquet, tmp_path / "acts.npz", batch_size=5,
                              target_null=tmp_path / "null.npz", null_seed=3)
    d, z = _read(acts), _read(tmp_path / "null.npz")
    assert set(z) >= {"activations", "positions", "headings", "traj_id", "null", "null_seed", "extent", "config"}
    assert str(z["null"]) == "target_mixture" and int(z["null_seed"]) == 3
    np.testing.assert_array_equal(z["positions"], d["positions"])
    np.testing.assert_array_equal(z["headings"], d["headings"])
    c, s = d["place_cell_centres"], float(d["place_cell_sigma_m"])
    e = -((d["positions"][..., None, :] - c) ** 2).sum(-1) / (2 * s * s)  # smoke preset: Gaussian targets
    code = np.exp(e - e.max(-1, keepdims=True))
    code /= code.sum(-1, keepdims=True)
    w = mixture_weights(len(c), d["activations"].shape[-1], 3)
    assert w.shape == (len(c), 32) and abs(w.std() * np.sqrt(len(c)) - 1) < 0.2
    np.testing.assert_allclose(z["activations"], code @ w, atol=2e-5)
    assert not np.allclose(mixture_weights(len(c), 32, 4), w)  # the seed matters
    from slgcm.errors import ConfigError

    with pytest.raises(ConfigError, match="other than the export itself"):
        export_activations(trained, dataset_parquet, tmp_path / "same.npz", target_null=tmp_path / "same.npz")
    assert not (tmp_path / "same.npz").exists() and not list(tmp_path.glob(".*tmp*"))


@pytest.mark.parametrize("suffix", [".h5", ".npz", ".parquet"])
def test_a_closed_writer_is_not_undone_by_a_later_error(tmp_path, suffix):
    """An error after close() (e.g. while closing the next file of an export) must not delete or break the file
    already renamed into place, and must surface as itself, not as a cleanup error."""
    from slgcm.outputs.writers import open_writer

    out = tmp_path / f"a{suffix}"
    block = {"activations": np.ones((2, 3, 4), np.float32), "positions": np.zeros((2, 3, 2), np.float32),
             "headings": np.zeros((2, 3), np.float32), "traj_id": np.arange(2)}
    shapes = {"activations": (3, 4), "positions": (3, 2), "headings": (3,), "traj_id": ()}
    with pytest.raises(RuntimeError, match="later failure"):
        with open_writer(out, 2, shapes, {"extent": np.zeros((2, 2)), "config": "{}", "seed": np.int64(0)}) as w:
            w.write(block)
            w.close()
            raise RuntimeError("later failure")
    assert out.is_file() and not list(tmp_path.glob(".*tmp*"))
    np.testing.assert_array_equal(_read(out)["activations"].reshape(2, 3, 4), block["activations"])
