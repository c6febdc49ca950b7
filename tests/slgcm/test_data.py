"""Reading datasets through datasets/FORMAT.md: both formats, errors, checksums, memory and stream modes."""

import json

import numpy as np
import pytest
import torch

from slgcm.data.datamodule import BatchIndexSampler, ShardStream, TrajectoryDataModule
from slgcm.data.manifest import TRAINING_FIELDS, read_manifest
from slgcm.data.shards import read_shard, verify_checksums
from slgcm.errors import ConfigError, DatasetError


def _all(dm, split):
    return dm.load_split(split)


def test_parquet_and_hdf5_give_the_same_arrays(dataset_parquet, dataset_h5):
    a = TrajectoryDataModule(str(dataset_parquet), mode="memory")
    b = TrajectoryDataModule(str(dataset_h5), mode="memory")
    for split in ("train", "eval"):
        xa, xb = _all(a, split), _all(b, split)
        for k in TRAINING_FIELDS:
            np.testing.assert_array_equal(xa[k], xb[k])
    assert _all(a, "train")["target_pos"].shape == (32, 20, 2)
    assert _all(a, "train")["ego_vel"].shape == (32, 20, 3)
    np.testing.assert_array_equal(a.extent, [[-1.0, 1.0], [-1.0, 1.0]])


def test_read_values_match_the_contract_identities(dataset_parquet):
    m = read_manifest(dataset_parquet)
    x = read_shard(m, m.split_shards("train")[0], ("init_pos", "target_pos", "ego_vel", "lin_vel", "traj_id"))
    pos = np.concatenate([x["init_pos"][:, None], x["target_pos"]], 1).astype(np.float64)
    step = np.linalg.norm(np.diff(pos, axis=1), axis=-1)
    np.testing.assert_allclose(np.abs(x["lin_vel"]) * m.dt, step, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(x["ego_vel"][..., 0], x["lin_vel"])
    np.testing.assert_array_equal(x["traj_id"], np.arange(16))


def test_unknown_schema_version_is_refused(make_dataset):
    root = make_dataset(schema_version=3)
    with pytest.raises(DatasetError, match=r"expected schema_version in \[1, 2\], got 3"):
        read_manifest(root)


def test_schema_version_2_needs_the_geometry(make_dataset):
    root = make_dataset(schema_version=2)  # the fixture writes no geometry
    with pytest.raises(DatasetError, match=r"'geometry' object \(schema_version 2"):
        read_manifest(root)


def test_missing_manifest_and_dir(tmp_path):
    with pytest.raises(DatasetError, match="does not exist"):
        read_manifest(tmp_path / "nope")
    with pytest.raises(DatasetError, match="manifest.json"):
        read_manifest(tmp_path)


def test_checksum_verification_detects_a_corrupt_shard(make_dataset):
    root = make_dataset(fmt="h5")
    m = read_manifest(root)
    verify_checksums(m)
    path = m.split_shards("eval")[0].path
    data = bytearray(path.read_bytes())
    data[-10] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(DatasetError, match="expected sha256"):
        verify_checksums(m)
    # verified by default as each shard is loaded: the eval split fails, the train split still loads
    dm = TrajectoryDataModule(str(root), mode="memory")
    assert len(dm.load_split("train")["ego_vel"]) == m.n_trajectories("train")
    with pytest.raises(DatasetError, match=r"for shard eval/eval-00000-of-\d+\.h5, got .*trajgen validate"):
        dm.load_split("eval")


def test_memory_loader_each_trajectory_once_per_epoch_and_reshuffled(dataset_parquet):
    dm = TrajectoryDataModule(str(dataset_parquet), batch_size=5, mode="memory", seed=0)
    loader = dm.train_dataloader()
    ids_by_epoch = []
    for epoch in (0, 1):
        loader.sampler.set_epoch(epoch)
        batches = list(loader)
        assert len(batches) == len(loader) == 32 // 5
        assert batches[0]["ego_vel"].shape == (5, 20, 3) and batches[0]["ego_vel"].dtype == torch.float32
        firsts = torch.cat([b["init_pos"][:, 0] for b in batches]).numpy()
        ids_by_epoch.append(firsts)
    allx = _all(dm, "train")["init_pos"][:, 0]
    for firsts in ids_by_epoch:
        assert len(set(firsts)) == 30 and set(firsts) <= set(allx)
    assert not np.array_equal(ids_by_epoch[0], ids_by_epoch[1])


def test_batch_sampler_ranks_are_disjoint_and_equal_sized():
    parts = [np.concatenate(list(BatchIndexSampler(23, 4, shuffle=True, seed=1, drop_last=True, rank=r,
                                                   world_size=2))) for r in (0, 1)]
    assert len(parts[0]) == len(parts[1]) == 8
    assert not set(parts[0]) & set(parts[1])
    ev = [np.concatenate(list(BatchIndexSampler(23, 4, shuffle=False, seed=1, drop_last=False, rank=r,
                                                world_size=2))) for r in (0, 1)]
    np.testing.assert_array_equal(np.concatenate(ev), np.arange(23))


def _stream_ids(stream):
    return [b["init_pos"][:, 0].numpy() for b in stream]


def test_stream_mode_serves_every_trajectory_and_splits_ranks(make_dataset):
    root = make_dataset(n_train_shards=4, per_shard=10)
    m = read_manifest(root)
    full = TrajectoryDataModule(str(root), mode="memory").load_split("train")["init_pos"][:, 0]
    s = ShardStream(m, "train", TRAINING_FIELDS, 4, shuffle=True, seed=0, drop_last=False, shuffle_shards=2)
    got = np.concatenate(_stream_ids(s))
    assert sorted(got) == sorted(full)
    assert not np.array_equal(got, full)  # shuffled across shards
    s.set_epoch(1)
    assert not np.array_equal(np.concatenate(_stream_ids(s)), got)
    ranks = [np.concatenate(_stream_ids(ShardStream(m, "train", TRAINING_FIELDS, 4, shuffle=True, seed=0,
                                                    drop_last=True, rank=r, world_size=2))) for r in (0, 1)]
    assert len(ranks[0]) == len(ranks[1]) == 20
    assert not set(ranks[0]) & set(ranks[1])


def test_stream_with_two_workers_and_hdf5(make_dataset):
    root = make_dataset(fmt="h5", n_train_shards=4, per_shard=8)
    dm = TrajectoryDataModule(str(root), batch_size=4, mode="stream", num_workers=2)
    ids = np.concatenate([b["init_pos"][:, 0].numpy() for b in dm.train_dataloader()])
    full = TrajectoryDataModule(str(root), mode="memory").load_split("train")["init_pos"][:, 0]
    assert sorted(ids) == sorted(full)


def test_auto_mode_threshold_and_config_errors(dataset_parquet):
    assert TrajectoryDataModule(str(dataset_parquet)).split_mode("train") == "memory"
    assert TrajectoryDataModule(str(dataset_parquet), memory_limit_mb=1e-3).split_mode("train") == "stream"
    with pytest.raises(ConfigError, match="mode"):
        TrajectoryDataModule(str(dataset_parquet), mode="disk")
    with pytest.raises(DatasetError, match="odom_ego_vel"):
        TrajectoryDataModule(str(dataset_parquet), velocity_field="odom_ego_vel").load_split("train")
    with pytest.raises(ConfigError, match="at least"):
        TrajectoryDataModule(str(dataset_parquet), batch_size=64).train_dataloader()


def test_manifest_split_errors(dataset_parquet):
    m = read_manifest(dataset_parquet)
    with pytest.raises(DatasetError, match="expected split 'test'"):
        m.split_shards("test")
    assert m.n_trajectories("eval") == json.loads((dataset_parquet / "manifest.json").read_text())["splits"][
        "eval"]["n_trajectories"]


def test_stream_batch_count_and_resume_position(make_dataset):
    """n_batches predicts what a rank yields, and the loader resumes at the right batch of the right epoch."""
    from slgcm.data.datamodule import _EpochLoader

    root = make_dataset(n_train_shards=3, per_shard=10)
    m = read_manifest(root)
    s = ShardStream(m, "train", TRAINING_FIELDS, 4, shuffle=True, seed=0, drop_last=True, shuffle_shards=2)
    for epoch in (0, 1):
        s.set_epoch(epoch)
        assert len(_stream_ids(s)) == s.n_batches(epoch) == 7
    done = [0]
    loader = _EpochLoader(s, batch_size=None, epoch_fn=lambda: 0, batches_fn=lambda: done[0],
                          n_batches_fn=lambda e: s.n_batches(e))
    s.set_epoch(1)
    want = _stream_ids(s)[3:]
    done[0] = 7 + 3  # a whole epoch and three batches of the next
    got = [b["init_pos"][:, 0].numpy() for b in loader]
    assert len(got) == len(want) and all(np.array_equal(a, b) for a, b in zip(got, want, strict=True))


def test_memory_loader_resume_position_skips_used_batches(dataset_parquet):
    from slgcm.data.datamodule import _EpochLoader

    dm = TrajectoryDataModule(str(dataset_parquet), batch_size=8, mode="memory", seed=0)
    arrays = dm.load_split("train")
    sampler = BatchIndexSampler(32, 8, shuffle=True, seed=0, drop_last=True)
    sampler.set_epoch(2)
    want = list(sampler)[1:]
    from slgcm.data.datamodule import ArrayBatches

    loader = _EpochLoader(ArrayBatches(arrays), sampler=sampler, batch_size=None, epoch_fn=lambda: 0,
                          batches_fn=lambda: 9, n_batches_fn=lambda e: len(sampler), constant=True)
    got = [b["init_pos"].numpy() for b in loader]
    assert len(got) == 3
    for g, idx in zip(got, want, strict=True):
        np.testing.assert_array_equal(g, arrays["init_pos"][idx])


@pytest.mark.parametrize("fmt", ["parquet", "h5"])
def test_reader_returns_exactly_what_the_fixture_wrote(make_dataset, fmt):
    """Independent reference: the fixture's own arrays, regenerated from its seeds (not another slgcm reader)."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("_slgcm_fixture_writer", Path(__file__).with_name("conftest.py"))
    writer = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(writer)
    make_trajectories = writer.make_trajectories

    root = make_dataset(fmt=fmt, n_train_shards=2, n_eval_shards=1, per_shard=16, T=20, side=2.0, dt=0.1, seed=0)
    m = read_manifest(root)
    for g, shard in enumerate(m.split_shards("train") + m.split_shards("eval")):
        want = make_trajectories(16, 20, 2.0, 0.1, np.random.default_rng(np.random.SeedSequence(0, spawn_key=(g,))))
        got = read_shard(m, shard, TRAINING_FIELDS)
        for k in TRAINING_FIELDS:
            np.testing.assert_array_equal(got[k], want[k], err_msg=f"{fmt} shard {g} {k}")
