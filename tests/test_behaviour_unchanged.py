"""The same seed gives the same dataset bytes and the same training losses as before the issue-14 reorganisation.

The recorded values in ``tests/golden/`` were made at commit 494fa9b (before any module moved) by running this
file as a script: ``python tests/test_behaviour_unchanged.py --record``. The test regenerates them through the
console scripts only (``trajgen generate``, ``slgcm-train``), so it does not depend on where a module lives.

Float results may differ in their last bits between hosts (numpy's and torch's SIMD paths differ, e.g. AVX-512 vs
AVX2), so the arrays are compared bit for bit when the host's numpy/torch CPU capability matches the recording, and
to a tight tolerance otherwise; shard bytes (sha256) are compared whenever the arrays are bit-identical, since the
bytes are then a deterministic function of them.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pyarrow.parquet as pq
import pytest

GOLDEN = Path(__file__).parent / "golden"
BIN = Path(sys.executable).parent
DATASETS = {
    # name: trajgen generate arguments
    "kinematic-parquet": ["--backend", "kinematic", "--format", "parquet", "--shards", "4", "--per-shard", "10",
                          "--steps", "50", "--seed", "3"],
    "kinematic-hdf5": ["--backend", "kinematic", "--format", "hdf5", "--shards", "2", "--per-shard", "3",
                       "--steps", "40", "--seed", "5", "--latency-steps", "2", "--noise"],
    "physics-parquet": ["--backend", "physics", "--format", "parquet", "--shards", "2", "--per-shard", "2",
                        "--steps", "30", "--seed", "1", "--noise", "--latency-steps", "1"],
}
RUNS = {
    # name: slgcm-train overrides, on the kinematic-parquet dataset
    "smoke": ["experiment=smoke", "seed=0", "trainer.max_steps=30", "trainer.log_every_n_steps=1",
              "trainer.limit_val_batches=0", "validate_after_fit=false"],
    "fast": ["experiment=fast", "seed=2", "trainer=cpu", "logger=csv", "trainer.max_steps=15",
             "trainer.log_every_n_steps=1", "trainer.limit_val_batches=0", "validate_after_fit=false",
             "trainer.enable_progress_bar=false", "data.mode=memory"],
}
ENV_ROLLOUTS = {
    # name: gym.make keyword arguments; the actions are fixed (ACTIONS), the reset seed is 11
    "env-kinematic": {"backend": "kinematic", "config": {"noise": {"enabled": True, "latency_steps": 2}}},
    "env-physics": {"backend": "physics", "config": {"noise": {"enabled": True, "latency_steps": 1}}},
}
ACTIONS = [3, 0, 6, 6, 1, 2, 5, 4, 3, 3, 0, 0, 6, 2, 4] * 2
COMMON_RUN = ["callbacks.activation_snapshots.every_n_steps=null", "trainer.enable_progress_bar=false"]


def _env():
    return dict(os.environ, OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")


def _capability():
    import torch

    return {"numpy": np.__version__, "torch": torch.__version__,
            "torch_cpu": torch.backends.cpu.get_cpu_capability()}


def _column(arr):
    """A Parquet column of nested fixed-size lists as one numpy array (n, *shape)."""
    shape = []
    while hasattr(arr, "flatten") and hasattr(arr.type, "list_size"):
        shape.append(arr.type.list_size)
        arr = arr.flatten()
    return arr.to_numpy(zero_copy_only=False).reshape(-1, *shape)


def generate(name, out):
    p = subprocess.run([str(BIN / "trajgen"), "generate", "--out", str(out), "--quiet", "--name", name,
                        *DATASETS[name]], capture_output=True, text=True, env=_env(), timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    manifest = json.loads((out / "manifest.json").read_text())
    arrays, shas = {}, {}
    for s in manifest["shards"]:
        path = out / s["path"]
        shas[s["path"]] = hashlib.sha256(path.read_bytes()).hexdigest()
        if path.suffix == ".parquet":
            table = pq.read_table(path)
            cols = {c: _column(table.column(c).combine_chunks()) for c in table.column_names}
        else:
            with h5py.File(path, "r") as f:
                cols = {k: f[k][()] for k in f}
        for c, v in cols.items():
            arrays[f"{s['path']}::{c}"] = v
    return arrays, shas


def env_rollout(name):
    """Observations and infos of one Gymnasium episode under the fixed ACTIONS, stacked (n_steps + 1, ...)."""
    import gymnasium as gym

    import trajgen  # noqa: F401  (registers the id)

    env = gym.make("trajgen/HuskySquare-v0", n_steps=len(ACTIONS), **ENV_ROLLOUTS[name])
    obs, _ = env.reset(seed=11)
    frames, infos = [obs], []
    for a in ACTIONS:
        obs, _, _, _, info = env.step(a)
        frames.append(obs)
        infos.append([info["cmd_ang"], info["applied_cmd_ang"]])
    env.close()
    out = {k: np.stack([f[k] for f in frames]) for k in frames[0]}
    out["info_cmd"] = np.array(infos)
    return out


def train_losses(name, data_root, out):
    run = out / name
    p = subprocess.run([str(BIN / "slgcm-train"), f"data.root={data_root}", f"hydra.run.dir={run}", *RUNS[name],
                        *COMMON_RUN], capture_output=True, text=True, env=_env(), cwd=out, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    with open(run / "csv" / "metrics.csv") as f:
        rows = [r for r in csv.DictReader(f) if r.get("train/loss")]
    return np.array([[int(r["step"]), float(r["train/loss"])] for r in rows])


def record(tmp):
    GOLDEN.mkdir(exist_ok=True)
    meta = {"commit": subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                                     cwd=Path(__file__).parent).stdout.strip(), **_capability(), "sha256": {}}
    for name in DATASETS:
        arrays, shas = generate(name, tmp / name)
        np.savez_compressed(GOLDEN / f"{name}.npz", **arrays)
        meta["sha256"][name] = shas
    for name in ENV_ROLLOUTS:
        np.savez_compressed(GOLDEN / f"{name}.npz", **env_rollout(name))
    for name in RUNS:
        np.save(GOLDEN / f"losses-{name}.npy", train_losses(name, tmp / "kinematic-parquet", tmp))
    (GOLDEN / "recorded.json").write_text(json.dumps(meta, indent=1) + "\n")


def _same_host():
    meta = json.loads((GOLDEN / "recorded.json").read_text())
    return all(meta[k] == v for k, v in _capability().items()), meta


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("golden")
    return tmp, {name: generate(name, tmp / name) for name in DATASETS}


@pytest.mark.parametrize("name", list(DATASETS))
def test_same_seed_gives_the_recorded_dataset(generated, name):
    _, results = generated
    arrays, shas = results[name]
    same_host, meta = _same_host()
    with np.load(GOLDEN / f"{name}.npz") as z:
        want = dict(z)
    assert sorted(arrays) == sorted(want)
    bit_identical = True
    for key, w in want.items():
        got = arrays[key]
        assert got.shape == w.shape and got.dtype == w.dtype, key
        if np.issubdtype(w.dtype, np.floating):
            np.testing.assert_allclose(got, w, rtol=1e-6, atol=1e-6, err_msg=key)
        else:
            np.testing.assert_array_equal(got, w, err_msg=key)
        bit_identical &= bool(np.array_equal(got, w))
    if same_host:
        assert bit_identical
    if bit_identical:
        assert shas == meta["sha256"][name]


@pytest.mark.parametrize("name", list(ENV_ROLLOUTS))
def test_same_seed_gives_the_recorded_env_rollout(name):
    got = env_rollout(name)
    same_host, _ = _same_host()
    with np.load(GOLDEN / f"{name}.npz") as z:
        want = dict(z)
    assert sorted(got) == sorted(want)
    for key, w in want.items():
        assert got[key].dtype == w.dtype, key
        if same_host:
            np.testing.assert_array_equal(got[key], w, err_msg=key)
        else:
            np.testing.assert_allclose(got[key], w, rtol=1e-6, atol=1e-6, err_msg=key)


@pytest.mark.parametrize("name", list(RUNS))
def test_same_seed_gives_the_recorded_training_losses(generated, tmp_path, name):
    tmp, _ = generated
    got = train_losses(name, tmp / "kinematic-parquet", tmp_path)
    want = np.load(GOLDEN / f"losses-{name}.npy")
    assert got.shape == want.shape and np.array_equal(got[:, 0], want[:, 0])
    same_host, _ = _same_host()
    if same_host:
        np.testing.assert_array_equal(got[:, 1], want[:, 1])
    else:
        np.testing.assert_allclose(got[:, 1], want[:, 1], rtol=1e-3)


if __name__ == "__main__":
    import tempfile

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--record", action="store_true", help="write tests/golden/ from this checkout")
    if parser.parse_args().record:
        with tempfile.TemporaryDirectory() as d:
            record(Path(d))
