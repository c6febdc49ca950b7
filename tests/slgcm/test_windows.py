"""Training windows (``data.window_steps``): each window is a slice of the dataset's own arrays, its initial pose is
the pose just before it, the starts are reproducible, resumable and cover 0..T-K, and bad K is one error line."""

import csv
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from slgcm.data.datamodule import BatchIndexSampler, ShardStream, TrajectoryDataModule, _EpochLoader
from slgcm.data.inputs import cut_windows
from slgcm.data.manifest import TRAINING_FIELDS, read_manifest
from slgcm.data.shards import read_shard
from slgcm.errors import ConfigError
from slgcm.training.train import train

T, K = 20, 7
FAST = ["trainer.enable_progress_bar=false", "callbacks.activation_snapshots.every_n_steps=null"]


def _raw(root, split="train"):
    """The split read shard by shard with read_shard, in file order (not through the data module)."""
    m = read_manifest(root)
    parts = [read_shard(m, s, TRAINING_FIELDS) for s in m.split_shards(split)]
    return {k: np.concatenate([p[k] for p in parts]) for k in TRAINING_FIELDS}


def _locate(raw, batch, k):
    """For each window of a batch, the (trajectory, start) whose slices it equals; asserts that there is one and
    that its initial pose is the recorded pose at start - 1 (the trajectory's own at start 0)."""
    found = []
    for j in range(len(batch["ego_vel"])):
        hits = [(i, s) for i in range(len(raw["ego_vel"])) for s in range(T - k + 1)
                if np.array_equal(batch["target_pos"][j], raw["target_pos"][i, s : s + k])]
        assert len(hits) == 1, hits
        i, s = hits[0]
        np.testing.assert_array_equal(batch["ego_vel"][j], raw["ego_vel"][i, s : s + k])
        np.testing.assert_array_equal(batch["target_hd"][j], raw["target_hd"][i, s : s + k])
        want_pos = raw["init_pos"][i] if s == 0 else raw["target_pos"][i, s - 1]
        want_hd = raw["init_hd"][i] if s == 0 else raw["target_hd"][i, s - 1]
        np.testing.assert_array_equal(batch["init_pos"][j], want_pos)
        assert batch["init_hd"][j] == want_hd
        found.append((i, s))
    return found


def _numpy(b):
    return {k: v.numpy() for k, v in b.items()}


@pytest.mark.parametrize("mode", ["memory", "stream"])
def test_a_window_is_the_slice_of_the_dataset_and_starts_after_the_pose_before_it(dataset_parquet, mode):
    raw = _raw(dataset_parquet)
    dm = TrajectoryDataModule(str(dataset_parquet), batch_size=8, mode=mode, seed=3, window_steps=K)
    batches = [_numpy(b) for b in dm.train_dataloader()]
    assert len(batches) == 4 and all(b["ego_vel"].shape == (8, K, 3) for b in batches)
    assert all(b["target_pos"].shape == (8, K, 2) and b["init_pos"].shape == (8, 2) for b in batches)
    hits = [h for b in batches for h in _locate(raw, b, K)]
    assert sorted(i for i, _ in hits) == list(range(32))  # one window per trajectory per epoch


def test_memory_windows_are_those_the_sampler_drew(dataset_parquet):
    """The sampler's (indices, starts) and cut_windows of the read_shard arrays give the batches bit for bit."""
    raw = _raw(dataset_parquet)
    dm = TrajectoryDataModule(str(dataset_parquet), batch_size=8, mode="memory", seed=5, window_steps=K)
    loader = dm.train_dataloader()
    loader.sampler.set_epoch(2)
    drawn = list(loader.sampler)
    for (idx, starts), batch in zip(drawn, loader, strict=True):
        want = cut_windows({k: v[idx] for k, v in raw.items()}, starts, K)
        for k in TRAINING_FIELDS:
            np.testing.assert_array_equal(batch[k].numpy(), want[k], err_msg=k)
        assert all(batch["init_pos"][j].numpy().tolist() == raw["target_pos"][i, s - 1].tolist()
                   for j, (i, s) in enumerate(zip(idx, starts, strict=True)) if s > 0)


@pytest.mark.parametrize("mode", ["memory", "stream"])
def test_same_seed_same_windows_and_each_epoch_draws_anew(dataset_parquet, mode):
    def epoch(seed, e):
        dm = TrajectoryDataModule(str(dataset_parquet), batch_size=8, mode=mode, seed=seed, window_steps=K)
        loader = dm.train_dataloader()
        (loader.sampler if mode == "memory" else loader.dataset).set_epoch(e)
        return np.concatenate([b["target_pos"].numpy() for b in loader])

    a = epoch(1, 0)
    np.testing.assert_array_equal(a, epoch(1, 0))
    assert not np.array_equal(a, epoch(1, 1)) and not np.array_equal(a, epoch(2, 0))


def test_window_starts_cover_0_to_T_minus_K_uniformly():
    s = BatchIndexSampler(32, 8, shuffle=True, seed=0, drop_last=True, window_steps=K, T=T)
    starts = []
    for e in range(100):
        s.set_epoch(e)
        starts.append(s.window_starts())
    counts = np.bincount(np.concatenate(starts), minlength=T - K + 1)
    assert len(counts) == T - K + 1 and counts.min() > 0  # every start 0..T-K, none beyond
    # 3200 draws over 14 starts: 228.6 expected each; a uniform draw stays within +-25 % (about 4 sigma)
    assert np.all(np.abs(counts / counts.mean() - 1) < 0.25), counts


def test_whole_length_windows_are_the_whole_trajectories(dataset_parquet):
    full = TrajectoryDataModule(str(dataset_parquet), batch_size=8, mode="memory", seed=0)
    win = TrajectoryDataModule(str(dataset_parquet), batch_size=8, mode="memory", seed=0, window_steps=T)
    for a, b in zip(full.train_dataloader(), win.train_dataloader(), strict=True):
        for k in TRAINING_FIELDS:
            assert a[k].numpy().tobytes() == b[k].numpy().tobytes()


def test_resumed_loaders_continue_with_the_windows_of_the_uninterrupted_pass(dataset_parquet, make_dataset):
    dm = TrajectoryDataModule(str(dataset_parquet), batch_size=8, mode="memory", seed=0, window_steps=K)
    arrays = dm.load_split("train")
    sampler = BatchIndexSampler(32, 8, shuffle=True, seed=0, drop_last=True, window_steps=K, T=T)
    sampler.set_epoch(2)
    want = [b["target_pos"].numpy() for b in
            _EpochLoader(dm.train_dataloader().dataset, sampler=sampler, batch_size=None, epoch_fn=lambda: 0,
                         batches_fn=lambda: 8, n_batches_fn=lambda e: len(sampler), constant=True)]
    got = [b["target_pos"].numpy() for b in
           _EpochLoader(dm.train_dataloader().dataset, sampler=sampler, batch_size=None, epoch_fn=lambda: 0,
                        batches_fn=lambda: 9, n_batches_fn=lambda e: len(sampler), constant=True)]
    assert len(want) == 4 and len(got) == 3 and arrays["target_pos"].shape == (32, T, 2)
    assert all(np.array_equal(a, b) for a, b in zip(got, want[1:], strict=True))

    root = make_dataset(n_train_shards=3, per_shard=10)
    stream = ShardStream(read_manifest(root), "train", TRAINING_FIELDS, 4, shuffle=True, seed=0, drop_last=True,
                         window_steps=K)
    stream.set_epoch(1)
    want = [b["target_pos"].numpy() for b in stream]
    done = [7 + 3]  # a whole epoch and three batches of the next
    loader = _EpochLoader(stream, batch_size=None, epoch_fn=lambda: 0, batches_fn=lambda: done[0],
                          n_batches_fn=lambda e: stream.n_batches(e))
    got = [b["target_pos"].numpy() for b in loader]
    assert len(got) == len(want) - 3 and all(np.array_equal(a, b) for a, b in zip(got, want[3:], strict=True))


def _losses(run_dir):
    with open(Path(run_dir) / "csv" / "metrics.csv") as f:
        return {int(r["step"]): float(r["train/loss"]) for r in csv.DictReader(f) if r.get("train/loss")}


def test_training_on_windows_resumes_mid_epoch_with_the_same_losses(compose_cfg, dataset_parquet, tmp_path):
    common = ["experiment=smoke", f"data.root={dataset_parquet}", "data.window_steps=5", *FAST,
              "trainer.limit_val_batches=0", "validate_after_fit=false", "trainer.log_every_n_steps=1"]
    train(compose_cfg(*common, "trainer.max_steps=12", f"paths.output_dir={tmp_path / 'full'}"))
    train(compose_cfg(*common, "trainer.max_steps=6", f"paths.output_dir={tmp_path / 'a'}"))
    last = tmp_path / "a" / "checkpoints" / "last.ckpt"
    train(compose_cfg(*common, "trainer.max_steps=12", f"ckpt_path={last}", f"paths.output_dir={tmp_path / 'b'}"))
    full, resumed = _losses(tmp_path / "full"), _losses(tmp_path / "b")
    assert sorted(full) == list(range(12)) and all(np.isfinite(list(full.values())))
    assert [resumed[s] for s in range(6, 12)] == [full[s] for s in range(6, 12)]


@pytest.mark.parametrize("k", [0, -3, T + 1, 2.5])
def test_bad_window_steps_is_a_config_error(dataset_parquet, k):
    with pytest.raises(ConfigError, match=rf"expected data.window_steps .* in 1..{T} .*got {k!r}; set data") as e:
        TrajectoryDataModule(str(dataset_parquet), window_steps=k)
    assert e.value.exit_code == 2 and "\n" not in str(e.value)


@pytest.mark.faults
@pytest.mark.parametrize("k", [T + 1])  # every bad k is checked in process above; the console script once
def test_bad_window_steps_gives_one_line_and_exit_2(dataset_parquet, tmp_path, k):
    env = dict(os.environ, OMP_NUM_THREADS="1")
    p = subprocess.run([str(Path(sys.executable).parent / "slgcm-train"), "experiment=smoke",
                        f"data.root={dataset_parquet}", f"data.window_steps={k}", f"hydra.run.dir={tmp_path / 'r'}"],
                       cwd=tmp_path, capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    lines = [x for x in p.stderr.splitlines() if x.startswith("slgcm-train: error:")]
    assert len(lines) == 1 and f"expected data.window_steps to be a whole number of steps in 1..{T}" in lines[0]
    assert f"got {k}; set data.window_steps=K" in lines[0]
    assert not (tmp_path / "r" / "checkpoints").exists()
