"""``slgcm-export --window-steps K`` and ``--untrained``: windowed exports are the network run on the dataset's own
slices from the pose before each, the untrained network is the checkpoint's architecture freshly drawn from its seed,
and bad K is one line and exit 2."""

import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch

from slgcm.data.datamodule import TrajectoryDataModule
from slgcm.data.inputs import tile_windows
from slgcm.model.network import GridCellNet
from slgcm.outputs.export import export_activations, run_network, untrained
from slgcm.training.build import load_checkpoint

BIN = Path(sys.executable).parent
N, T = 16, 20  # the fixture's eval split


def _read(path):
    with h5py.File(path) as f:
        return {k: f[k][()] for k in f}


def test_tile_windows_are_the_consecutive_slices_with_the_pose_before_each():
    rng = np.random.default_rng(0)
    n, T_, K = 3, 10, 3
    arrays = {"init_pos": rng.normal(size=(n, 2)), "init_hd": rng.normal(size=n), "ego_vel": rng.normal(size=(n, T_, 3)),
              "target_pos": rng.normal(size=(n, T_, 2)), "target_hd": rng.normal(size=(n, T_)),
              "traj_id": np.arange(n) + 40}
    w = tile_windows(arrays, K)
    per = T_ // K  # 3 windows; the last step is dropped
    assert w["ego_vel"].shape == (n * per, K, 3) and w["target_pos"].shape == (n * per, K, 2)
    for i in range(n):
        for j in range(per):
            r, s = i * per + j, j * K
            np.testing.assert_array_equal(w["ego_vel"][r], arrays["ego_vel"][i, s : s + K])
            np.testing.assert_array_equal(w["target_hd"][r], arrays["target_hd"][i, s : s + K])
            pose = (arrays["init_pos"][i], arrays["init_hd"][i]) if s == 0 else \
                (arrays["target_pos"][i, s - 1], arrays["target_hd"][i, s - 1])
            np.testing.assert_array_equal(w["init_pos"][r], pose[0])
            assert w["init_hd"][r] == pose[1] and w["traj_id"][r] == 40 + i


def test_windowed_export_is_the_network_run_on_each_window(trained, dataset_parquet, tmp_path):
    K = 6
    d = _read(export_activations(trained, dataset_parquet, tmp_path / "w.h5", window_steps=K, batch_size=5))
    per = T // K
    assert d["activations"].shape == (N * per, K, 32) and d["positions"].shape == (N * per, K, 2)
    assert int(d["window_steps"]) == K
    eval_data = TrajectoryDataModule(str(dataset_parquet)).load_split("eval")
    # brute force: window by window, the network started from the recorded pose before the window
    loaded = load_checkpoint(trained)
    for i, j in [(0, 0), (0, 2), (5, 1), (15, 2)]:
        s = j * K
        block = {k: eval_data[k][i : i + 1] for k in ("init_pos", "init_hd", "ego_vel", "target_pos", "target_hd")}
        block = {**block, "ego_vel": block["ego_vel"][:, s : s + K], "target_pos": block["target_pos"][:, s : s + K],
                 "target_hd": block["target_hd"][:, s : s + K]}
        if s:
            block["init_pos"] = eval_data["target_pos"][i : i + 1, s - 1]
            block["init_hd"] = eval_data["target_hd"][i : i + 1, s - 1]
        want = run_network(loaded.net, loaded.place, loaded.hd, block, loaded.decode_k)
        np.testing.assert_allclose(d["activations"][i * per + j], want["activations"][0], atol=1e-6)
        np.testing.assert_array_equal(d["positions"][i * per + j], eval_data["target_pos"][i, s : s + K])
    # the first window of each trajectory is the whole-trajectory export's first K steps
    whole = _read(export_activations(trained, dataset_parquet, tmp_path / "a.h5"))
    assert "window_steps" not in whole
    np.testing.assert_allclose(d["activations"][::per], whole["activations"][:, :K], atol=1e-6)


def test_untrained_network_is_the_same_architecture_drawn_afresh_from_the_seed(trained, dataset_parquet, tmp_path):
    loaded = load_checkpoint(trained)
    fresh = untrained(loaded)
    assert fresh.global_step == 0 and fresh.net is not loaded.net
    # independent: a new GridCellNet of the stored architecture, seeded the same way
    cfg = {k: v for k, v in loaded.config["model"]["net"].items() if k != "_target_"}
    torch.manual_seed(7)
    ref = GridCellNet(n_place=loaded.place.n_cells, n_hd=loaded.hd.n_cells, **cfg)
    torch.manual_seed(7)
    ref.reset_parameters(cfg.get("init", "pytorch"))
    for (name, a), (_, b) in zip(fresh.net.state_dict().items(), ref.state_dict().items(), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0, msg=name)
    trained_w = loaded.net.state_dict()["lstm.weight_hh_l0"]
    assert not torch.equal(trained_w, fresh.net.state_dict()["lstm.weight_hh_l0"])  # the trained one is untouched
    assert torch.equal(trained_w, load_checkpoint(trained).net.state_dict()["lstm.weight_hh_l0"])
    a = _read(export_activations(trained, dataset_parquet, tmp_path / "u.h5", untrained_network=True))
    b = _read(export_activations(trained, dataset_parquet, tmp_path / "u2.h5", untrained_network=True))
    assert int(a["global_step"]) == 0
    np.testing.assert_array_equal(a["activations"], b["activations"])


@pytest.mark.parametrize("k", ["0", str(T + 1), "-3"])
def test_bad_window_steps_gives_one_line_and_exit_2(trained, dataset_parquet, tmp_path, k):
    p = subprocess.run([str(BIN / "slgcm-export"), str(trained), "--data", str(dataset_parquet), "--out",
                        str(tmp_path / "a.h5"), "--window-steps", k], capture_output=True, text=True)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert p.stderr.strip().count("\n") == 0 and f"1..{T}" in p.stderr, p.stderr
    assert not (tmp_path / "a.h5").exists()


def test_eval_of_a_network_trained_on_windows_counts_beyond_training_from_k(trained, dataset_parquet):
    import dataclasses

    from slgcm.outputs.evaluate import evaluate

    loaded = load_checkpoint(trained)
    windowed = dataclasses.replace(loaded, config={**loaded.config, "data": {**loaded.config["data"], "window_steps": 5}})
    res = evaluate(windowed, dataset_parquet)
    assert res.trained_T == 5 and len(res.pos_err_cm) == T
    assert res.summary()["pos_err_cm"] == pytest.approx(res.pos_err_cm[:5].mean())
    assert evaluate(loaded, dataset_parquet).trained_T == T
