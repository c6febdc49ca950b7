"""Fixtures for the slgcm tests.

``write_dataset`` is an independent, minimal writer of the trajectory format in ``datasets/FORMAT.md`` (schema
version 1, Parquet or HDF5 shards plus ``manifest.json``). It does not import trajgen, so these tests also check
that the written contract is enough to read a dataset.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import h5py
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra

from slgcm.training.train import config_dir

# Two xdist workers share two cores: one thread each avoids OpenMP oversubscription.
torch.set_num_threads(1)


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def make_trajectories(n, T, side, dt, rng, speed=0.5, turn_std=0.3):
    """A random walk in the square [-side/2, side/2]^2 that obeys the exact identities of FORMAT.md."""
    half = side / 2 * 0.98
    pos = np.empty((n, T + 1, 2))
    hd = np.empty((n, T + 1))
    pos[:, 0] = rng.uniform(-half, half, size=(n, 2))
    hd[:, 0] = rng.uniform(-np.pi, np.pi, size=n)
    for t in range(T):
        hd[:, t + 1] = _wrap(hd[:, t] + rng.normal(0, turn_std, n))
        step = speed * dt * rng.uniform(0.2, 1.8, n)
        nxt = pos[:, t] + step[:, None] * np.stack([np.cos(hd[:, t + 1]), np.sin(hd[:, t + 1])], -1)
        pos[:, t + 1] = np.clip(nxt, -half, half)
    pos, hd = pos.astype(np.float32), hd.astype(np.float32)
    dhd = _wrap(np.diff(hd.astype(np.float64), axis=1))
    lin = (np.linalg.norm(np.diff(pos.astype(np.float64), axis=1), axis=-1) / dt).astype(np.float32)
    ang = (dhd / dt).astype(np.float32)
    ego = np.stack([lin, np.sin(ang * dt), np.cos(ang * dt)], -1).astype(np.float32)
    return {
        "init_pos": pos[:, 0], "init_hd": hd[:, 0], "target_pos": pos[:, 1:], "target_hd": hd[:, 1:],
        "lin_vel": lin, "ang_vel": ang, "ego_vel": ego,
        "action": rng.integers(0, 7, size=(n, T)).astype(np.int8),
        "cmd_ang": np.zeros((n, T), np.float32),
    }


FIELDS = {
    "traj_id": ("int64", []), "init_pos": ("float32", [2]), "init_hd": ("float32", []),
    "target_pos": ("float32", ["T", 2]), "target_hd": ("float32", ["T"]), "lin_vel": ("float32", ["T"]),
    "ang_vel": ("float32", ["T"]), "ego_vel": ("float32", ["T", 3]), "action": ("int8", ["T"]),
    "cmd_ang": ("float32", ["T"]),
}


def _parquet_table(arrays):
    cols = {}
    for name, arr in arrays.items():
        flat = pa.array(np.ascontiguousarray(arr).reshape(-1))
        for d in reversed(arr.shape[1:]):
            flat = pa.FixedSizeListArray.from_arrays(flat, d)
        cols[name] = flat
    return pa.table(cols)


def write_dataset(root, *, fmt="parquet", n_train_shards=2, n_eval_shards=1, per_shard=16, T=20, side=2.0,
                  dt=0.1, seed=0, schema_version=1):
    """Write a complete dataset directory and return its path."""
    root = Path(root)
    ext = {"parquet": "parquet", "h5": "h5"}[fmt]
    shards = []
    n_total = n_train_shards + n_eval_shards
    for g in range(n_total):
        split, index, count = ("train", g, n_train_shards) if g < n_train_shards else (
            "eval", g - n_train_shards, n_eval_shards)
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(g,)))
        arrays = {"traj_id": np.arange(g * per_shard, (g + 1) * per_shard, dtype=np.int64)}
        arrays.update(make_trajectories(per_shard, T, side, dt, rng))
        rel = f"{split}/{split}-{index:05d}-of-{count:05d}.{ext}"
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        meta = {"schema_version": 1, "split": split, "shard_index": g, "seed": seed}
        if fmt == "parquet":
            table = _parquet_table(arrays).replace_schema_metadata({f"trajgen.{k}": str(v) for k, v in meta.items()})
            pq.write_table(table, path, compression="zstd", row_group_size=1000)
        else:
            with h5py.File(path, "w") as f:
                for name, arr in arrays.items():
                    f.create_dataset(name, data=arr, chunks=(min(1000, per_shard), *arr.shape[1:]),
                                     compression="gzip", compression_opts=1, shuffle=True)
                f.attrs.update(meta)
        shards.append({
            "split": split, "index": index, "global_index": g, "path": rel, "n_trajectories": per_shard,
            "seed": seed, "sha256": hashlib.sha256(path.read_bytes()).hexdigest(), "bytes": path.stat().st_size,
            "traj_id_first": g * per_shard, "traj_id_last": (g + 1) * per_shard - 1,
        })
    manifest = {
        "schema_version": schema_version, "dataset_version": "1.0.0", "name": root.name,
        "created_utc": "2026-12-12T00:00:00Z", "versions": {}, "config": {"seed": seed},
        "dt": dt, "T": T, "seed": seed, "format": fmt, "backend": "fixture",
        "arena": {"side_m": side, "xmin": -side / 2, "xmax": side / 2, "ymin": -side / 2, "ymax": side / 2},
        "fields": {k: {"dtype": d, "shape": s} for k, (d, s) in FIELDS.items()},
        "splits": {"train": {"n_shards": n_train_shards, "n_trajectories": n_train_shards * per_shard},
                   "eval": {"n_shards": n_eval_shards, "n_trajectories": n_eval_shards * per_shard}},
        "shards": shards, "coverage": {},
    }
    tmp = root / f"manifest.json.tmp-{os.getpid()}"
    tmp.write_text(json.dumps(manifest, indent=1))
    tmp.replace(root / "manifest.json")
    return root


@pytest.fixture(scope="session")
def dataset_parquet(tmp_path_factory):
    return write_dataset(tmp_path_factory.mktemp("ds") / "pq", fmt="parquet")


@pytest.fixture(scope="session")
def dataset_h5(tmp_path_factory):
    return write_dataset(tmp_path_factory.mktemp("ds") / "h5", fmt="h5")


@pytest.fixture(scope="session")
def parquet_table():
    """The Parquet table of a dict of (n, ...) arrays in the layout of datasets/FORMAT.md (fixed-size lists)."""
    return _parquet_table


@pytest.fixture(scope="session")
def dataset_writer():
    """:func:`write_dataset` itself, for fixtures of any scope."""
    return write_dataset


@pytest.fixture
def make_dataset(tmp_path):
    def make(name="ds", **kw):
        return write_dataset(tmp_path / name, **kw)

    return make


@pytest.fixture
def compose_cfg(tmp_path):
    """Compose the real ``configs/train.yaml`` with overrides, writing into ``tmp_path``."""

    def make(*overrides):
        GlobalHydra.instance().clear()
        with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
            cfg = compose("train", overrides=[f"paths.output_dir={tmp_path / 'run'}", *overrides])
        return cfg

    yield make
    GlobalHydra.instance().clear()


def _train_smoke(data_root, out, *, seed, snapshot_every=None):
    """Train the smoke preset on ``data_root`` into ``out``; the path of its last.ckpt."""
    from slgcm.training.train import train

    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        cfg = compose("train", overrides=["experiment=smoke", f"data.root={data_root}", f"paths.output_dir={out}",
                                          f"callbacks.activation_snapshots.every_n_steps={snapshot_every or 'null'}",
                                          f"seed={seed}"])
    GlobalHydra.instance().clear()
    train(cfg)
    return Path(out) / "checkpoints" / "last.ckpt"


@pytest.fixture(scope="session")
def train_smoke():
    """``train_smoke(data_root, out, seed=, snapshot_every=None)``: the smoke preset trained; its last.ckpt."""
    return _train_smoke


@pytest.fixture(scope="session")
def trained(tmp_path_factory, dataset_parquet):
    """A smoke network trained for 20 steps (seed 7): its last.ckpt."""
    return _train_smoke(dataset_parquet, tmp_path_factory.mktemp("trained"), seed=7)
