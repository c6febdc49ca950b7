"""``data.velocity_input``: values against hand-computed arrays, the network's input size, a smoke training run with
each setting, export and evaluation of a checkpoint trained with allocentric input, and bad input."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from slgcm.data.datamodule import TrajectoryDataModule
from slgcm.data.inputs import velocity_inputs
from slgcm.data.manifest import TRAINING_FIELDS, read_manifest
from slgcm.data.shards import read_shard
from slgcm.errors import ConfigError
from slgcm.training.build import build_parts, load_checkpoint
from slgcm.training.train import train

SIZES = {"egocentric": 3, "allocentric": 2, "egocentric+heading": 5}
GOLDEN_CKPT = Path(__file__).parents[1] / "golden" / "smoke-before-the-move.ckpt"


def test_values_against_hand_computed_arrays():
    c, s = np.cos(0.3), np.sin(0.3)
    ego = np.array([[[1.0, 0.1, 0.99], [2.0, -0.2, 0.98], [0.5, 0.0, 1.0]]], np.float32)  # (1, 3, 3)
    hd = np.array([[0.0, np.pi / 2, 0.3]], np.float32)  # (1, 3): target_hd of each step
    assert velocity_inputs(ego, hd, "egocentric") is ego
    allo = velocity_inputs(ego, hd, "allocentric")
    assert allo.shape == (1, 3, 2) and allo.dtype == np.float32
    np.testing.assert_allclose(allo[0], [[1.0, 0.0], [0.0, 2.0], [0.5 * c, 0.5 * s]], atol=1e-7)
    both = velocity_inputs(ego, hd, "egocentric+heading")
    assert both.shape == (1, 3, 5) and both.dtype == np.float32
    np.testing.assert_array_equal(both[..., :3], ego)
    np.testing.assert_allclose(both[0, :, 3:], [[1.0, 0.0], [0.0, 1.0], [c, s]], atol=1e-7)
    with pytest.raises(ConfigError, match="expected data.velocity_input in egocentric/allocentric/"):
        velocity_inputs(ego, hd, "polar")


@pytest.mark.parametrize("name", ["allocentric", "egocentric+heading"])
def test_batches_carry_the_transform_of_the_dataset_arrays(dataset_parquet, name):
    m = read_manifest(dataset_parquet)
    raw = {k: np.concatenate([read_shard(m, s, TRAINING_FIELDS)[k] for s in m.split_shards("eval")])
           for k in TRAINING_FIELDS}
    dm = TrajectoryDataModule(str(dataset_parquet), eval_batch_size=16, mode="memory", velocity_input=name)
    got = next(iter(dm.val_dataloader()))["ego_vel"].numpy()
    v, th = raw["ego_vel"][:16, :, 0].astype(np.float64), raw["target_hd"][:16].astype(np.float64)
    want = (np.stack([v * np.cos(th), v * np.sin(th)], -1) if name == "allocentric" else
            np.concatenate([raw["ego_vel"][:16], np.stack([np.cos(th), np.sin(th)], -1)], -1))
    assert got.shape == (16, 20, SIZES[name])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-6)
    # the allocentric input integrates to the recorded path, sum of v dt (cos, sin) = displacement (dt = 0.1 s),
    # wherever the fixture's walk was not clipped at a wall (|x|, |y| < 0.98 m)
    if name == "allocentric":
        free = np.abs(raw["target_pos"][:16]).max(axis=(1, 2)) < 0.979
        disp = raw["target_pos"][:16, -1] - raw["init_pos"][:16]
        assert free.sum() >= 3
        np.testing.assert_allclose(got[free].sum(1) * 0.1, disp[free], atol=1e-4)


@pytest.mark.parametrize("name", list(SIZES))
def test_network_input_size_follows_the_data_config(compose_cfg, name):
    cfg = compose_cfg("experiment=smoke", f"data.velocity_input={name}")
    _, _, net = build_parts(cfg, [[-1, 1], [-1, 1]])
    assert net.lstm.input_size == SIZES[name] and net.velocity_input == name


def test_a_checkpoint_without_the_key_is_egocentric():
    loaded = load_checkpoint(GOLDEN_CKPT)
    assert "velocity_input" not in loaded.config["data"]
    assert loaded.net.lstm.input_size == 3 and loaded.net.velocity_input == "egocentric"


@pytest.fixture(scope="module")
def runs(tmp_path_factory, dataset_parquet):
    """A 20-step smoke run (snapshots every 10 steps) with each velocity input: name -> run directory."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from slgcm.training.train import config_dir

    out = {}
    for name in SIZES:
        run = tmp_path_factory.mktemp("vi") / name
        GlobalHydra.instance().clear()
        with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
            cfg = compose("train", overrides=["experiment=smoke", f"data.root={dataset_parquet}", "seed=3",
                                              f"data.velocity_input={name}", f"paths.output_dir={run}"])
        GlobalHydra.instance().clear()
        train(cfg)
        out[name] = run
    return out


@pytest.mark.parametrize("name", list(SIZES))
def test_smoke_training_with_each_velocity_input(runs, name):
    import csv

    run = runs[name]
    with open(run / "csv" / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    losses = [float(r["train/loss"]) for r in rows if r.get("train/loss")]
    assert losses and np.all(np.isfinite(losses))
    assert [float(r["val/pos_err_cm"]) for r in rows if r.get("val/pos_err_cm")]
    ckpt = torch.load(run / "checkpoints" / "last.ckpt", weights_only=False)
    cfg = ckpt["slgcm"]["config"]
    assert cfg["data"]["velocity_input"] == name and cfg["model"]["net"]["input_size"] == SIZES[name]
    assert ckpt["state_dict"]["net.lstm.weight_ih_l0"].shape[1] == SIZES[name]
    with np.load(run / "snapshots" / "step_00000020.npz") as z:  # snapshots fed the same input
        assert z["activations"].shape == (16, 20, 32)


def test_export_and_eval_of_an_allocentric_checkpoint(runs, dataset_parquet, tmp_path):
    from slgcm.outputs.evaluate import evaluate
    from slgcm.outputs.export import export_activations

    ckpt = runs["allocentric"] / "checkpoints" / "last.ckpt"
    out = export_activations(ckpt, dataset_parquet, tmp_path / "a.npz", batch_size=7)
    loaded = load_checkpoint(ckpt)
    assert loaded.net.lstm.input_size == 2
    m = read_manifest(dataset_parquet)
    raw = read_shard(m, m.split_shards("eval")[0], TRAINING_FIELDS)
    v, th = raw["ego_vel"][..., 0].astype(np.float64), raw["target_hd"].astype(np.float64)
    vel = torch.as_tensor(np.stack([v * np.cos(th), v * np.sin(th)], -1), dtype=torch.float32)
    with torch.no_grad():
        want = loaded.net(vel, loaded.place.code(torch.as_tensor(raw["init_pos"])),
                          loaded.hd.code(torch.as_tensor(raw["init_hd"]))).bottleneck.numpy()
    with np.load(out) as z:
        assert z["activations"].shape == (16, 20, 32)
        np.testing.assert_allclose(z["activations"], want, rtol=0, atol=1e-5)
    result = evaluate(ckpt, dataset_parquet)
    assert result.n == 16 and np.all(np.isfinite(result.pos_err_cm))


def test_noise_of_the_wrong_size_is_a_config_error(compose_cfg, dataset_parquet):
    cfg = compose_cfg("experiment=smoke", f"data.root={dataset_parquet}", "data.velocity_input=allocentric",
                      "model.input_noise_std=[0.1,0.1,0.1]")
    with pytest.raises(ConfigError, match=r"expected model.input_noise_std to have 2 values"):
        train(cfg)


@pytest.mark.faults
def test_unknown_velocity_input_gives_one_line_and_exit_2(dataset_parquet, tmp_path):
    env = dict(os.environ, OMP_NUM_THREADS="1")
    p = subprocess.run([str(Path(sys.executable).parent / "slgcm-train"), "experiment=smoke",
                        f"data.root={dataset_parquet}", "data.velocity_input=polar",
                        f"hydra.run.dir={tmp_path / 'r'}"],
                       cwd=tmp_path, capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    lines = [x for x in p.stderr.splitlines() if x.startswith("slgcm-train: error:")]
    assert len(lines) == 1
    assert "expected data.velocity_input in egocentric/allocentric/egocentric+heading, got 'polar'; set" in lines[0]
    assert not (tmp_path / "r" / "checkpoints").exists()
