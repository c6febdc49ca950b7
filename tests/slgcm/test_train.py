"""Training end to end: the console script, a two-point sweep, reproducibility, resume and overfitting."""

import csv
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from slgcm.training.precision import cpu_bf16_lstm_supported
from slgcm.training.train import train

BIN = Path(sys.executable).parent
FAST = ["trainer.enable_progress_bar=false", "callbacks.activation_snapshots.every_n_steps=null"]


def _rows(run_dir):
    with open(Path(run_dir) / "csv" / "metrics.csv") as f:
        return list(csv.DictReader(f))


def _train_losses(run_dir):
    return {int(r["step"]): float(r["train/loss"]) for r in _rows(run_dir) if r.get("train/loss")}


def _run(args, cwd, **kw):
    env = dict(os.environ, OMP_NUM_THREADS="1")
    return subprocess.run([str(BIN / "slgcm-train"), *args], cwd=cwd, capture_output=True, text=True, env=env,
                          timeout=300, **kw)


def test_slgcm_train_smoke_console_script(dataset_parquet, tmp_path):
    run = tmp_path / "run"
    p = _run(["experiment=smoke", f"data.root={dataset_parquet}", f"hydra.run.dir={run}", "logger=default"],
             cwd=tmp_path)
    assert p.returncode == 0, p.stderr[-2000:]
    # Lightning 2.6's use of a torch class deprecated in 2.13 warned on every run; slgcm-train silences that one
    assert "LeafSpec" not in p.stderr + p.stdout
    assert (run / "checkpoints" / "last.ckpt").is_file()
    assert list((run / "tensorboard").glob("events.out.tfevents.*"))
    assert (run / "checkpoints" / "step_00000020.ckpt").is_file()
    cfg = yaml.safe_load((run / ".hydra" / "config.yaml").read_text())
    assert cfg["seed"] == 0 and cfg["trainer"]["max_steps"] == 20
    losses = _train_losses(run)
    assert max(losses) == 19 and all(np.isfinite(list(losses.values())))
    val = [r for r in _rows(run) if r.get("val/pos_err_cm")]
    assert val and 0 < float(val[-1]["val/pos_err_cm"]) < 300  # arena diagonal is 283 cm
    snaps = sorted((run / "snapshots").glob("step_*.npz"))
    assert [s.name for s in snaps] == ["step_00000000.npz", "step_00000010.npz", "step_00000020.npz"]
    with np.load(snaps[-1]) as z:
        assert z["activations"].shape == (16, 20, 32) and int(z["global_step"]) == 20
    ckpt = torch.load(run / "checkpoints" / "last.ckpt", weights_only=False)
    assert ckpt["slgcm"]["seed"] == 0
    assert ckpt["state_dict"]["place.centres"].shape == (32, 2)
    assert not list(tmp_path.glob("outputs"))


def test_two_point_multirun_sweep(dataset_parquet, tmp_path):
    sweep = tmp_path / "sweep"
    p = _run(["-m", "experiment=smoke", f"data.root={dataset_parquet}", "optim.lr=1e-3,3e-2",
              f"hydra.sweep.dir={sweep}", "trainer.max_steps=10", "trainer.log_every_n_steps=1", *FAST],
             cwd=tmp_path)
    assert p.returncode == 0, p.stderr[-2000:]
    lrs = []
    for job in ("0", "1"):
        assert (sweep / job / "checkpoints" / "last.ckpt").is_file()
        lrs.append(yaml.safe_load((sweep / job / ".hydra" / "config.yaml").read_text())["optim"]["lr"])
    assert lrs == [1e-3, 3e-2]
    a, b = _train_losses(sweep / "0"), _train_losses(sweep / "1")
    # Same seed and data: the same loss before the first update, then the learning rates act.
    assert a[0] == b[0] and a[9] != b[9]


@pytest.mark.faults
@pytest.mark.parametrize("overrides,error,msg", [
    (["data.verify=false"], "DatasetError", "expected a readable shard"),
    (["ckpt_path={tmp}"], "ConfigError", "which is a folder"),
    # trainer.max_steps=-1 alone ran until the disk was full
    (["trainer.max_steps=-1"], "ConfigError", "expected a bound on training, got trainer.max_steps=-1"),
], ids=["damaged_shard_unverified", "checkpoint_folder", "unbounded"])
def test_bad_input_is_a_typed_error_before_training(compose_cfg, make_dataset, tmp_path, overrides, error, msg):
    """The same path as the console script's (its one line and status 2 come from the error's type), in process."""
    import slgcm.errors

    damaged = make_dataset("damaged")
    (damaged / "train" / "train-00001-of-00002.parquet").write_bytes(b"junk" * 64)
    cfg = compose_cfg("experiment=smoke", f"data.root={damaged}", *FAST, *(o.format(tmp=tmp_path) for o in overrides))
    with pytest.raises(getattr(slgcm.errors, error), match=msg) as info:
        train(cfg)
    assert info.value.exit_code == 2 and "\n" not in str(info.value)
    assert not (tmp_path / "run" / "checkpoints").exists()


@pytest.mark.faults
@pytest.mark.parametrize("case", ["missing_data", "no_gpu", "damaged_shard", "damaged_shard_in_a_worker", "bad_seed",
                                  "bad_lr", "not_a_checkpoint", "unknown_key", "unknown_preset", "bad_syntax"])
def test_bad_input_gives_one_line_and_nonzero_exit(dataset_parquet, make_dataset, tmp_path, case):
    if case == "no_gpu" and torch.cuda.is_available():
        pytest.skip("a GPU is present")
    damaged = make_dataset("damaged")
    (damaged / "train" / "train-00001-of-00002.parquet").write_bytes(b"junk" * 64)
    args, msg = {
        "damaged_shard": ([f"data.root={damaged}"], "for shard train/train-00001-of-00002.parquet, got "),
        # raised in a DataLoader worker, it reached the main process with the worker's traceback in its message
        "damaged_shard_in_a_worker": ([f"data.root={damaged}", "data.mode=stream", "data.num_workers=1"],
                                      "for shard train/train-00001-of-00002.parquet, got "),

        # these three ended in tracebacks (int('abc'), torch's "Invalid learning rate", Lightning's torch.load)
        "bad_seed": ([f"data.root={dataset_parquet}", "seed=abc"], "expected an integer seed"),
        "bad_lr": ([f"data.root={dataset_parquet}", "optim.lr=-1"], "Invalid learning rate"),
        "not_a_checkpoint": ([f"data.root={dataset_parquet}", f"ckpt_path={dataset_parquet / 'manifest.json'}"],
                             "expected a torch checkpoint"),
        "missing_data": ([f"data.root={tmp_path / 'missing'}"], "expected a dataset directory"),
        "no_gpu": ([f"data.root={dataset_parquet}", "trainer.accelerator=gpu"], "No supported gpu backend"),
        # Hydra reports these in 5-15 lines; slgcm-train composes the config first and says it in one
        "unknown_key": (["optim.lrr=1"], "Could not override 'optim.lrr'; To append to your config use +optim.lrr=1"),
        "unknown_preset": (["cells=nope"], "Available options in 'cells': dos, gaussian, onehot"),
        "bad_syntax": (["data.root"], "Error parsing override 'data.root'"),
    }[case]
    p = _run(["experiment=smoke", *args, f"hydra.run.dir={tmp_path / 'r'}"], cwd=tmp_path)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr
    lines = [x for x in p.stderr.splitlines() if x.startswith("slgcm-train: error:")]
    assert len(lines) == 1 and msg in lines[0]
    if case in ("unknown_key", "unknown_preset", "bad_syntax"):
        assert p.stderr.count("\n") == 1  # nothing else: the run never started


def test_same_seed_same_first_100_losses(compose_cfg, dataset_parquet, tmp_path):
    def run(seed, out):
        cfg = compose_cfg("experiment=smoke", f"data.root={dataset_parquet}", f"seed={seed}", *FAST,
                          "trainer.max_steps=100", "trainer.log_every_n_steps=1", "trainer.limit_val_batches=0",
                          "validate_after_fit=false", f"paths.output_dir={tmp_path / out}")
        train(cfg)
        return _train_losses(tmp_path / out)

    a, b, c = run(0, "a"), run(0, "b"), run(1, "c")
    assert sorted(a) == list(range(100))
    assert [a[i] for i in range(100)] == [b[i] for i in range(100)]
    assert a[0] != c[0]


def test_resume_from_checkpoint_continues(compose_cfg, dataset_parquet, tmp_path):
    common = ["experiment=smoke", f"data.root={dataset_parquet}", *FAST, "trainer.limit_val_batches=0",
              "validate_after_fit=false", "trainer.log_every_n_steps=1"]
    train(compose_cfg(*common, "trainer.max_steps=12", f"paths.output_dir={tmp_path / 'first'}"))
    last = tmp_path / "first" / "checkpoints" / "last.ckpt"
    before = torch.load(last, weights_only=False)
    assert before["global_step"] == 12
    train(compose_cfg(*common, "trainer.max_steps=24", f"ckpt_path={last}", f"paths.output_dir={tmp_path / 'second'}"))
    after = torch.load(tmp_path / "second" / "checkpoints" / "last.ckpt", weights_only=False)
    assert after["global_step"] == 24
    # Adam's step counter carried over: 12 restored + 12 new updates.
    assert int(next(iter(after["optimizer_states"][0]["state"].values()))["step"]) == 24
    assert sorted(_train_losses(tmp_path / "second")) == list(range(12, 24))
    w0 = before["state_dict"]["net.pc_head.weight"]
    assert not torch.equal(w0, after["state_dict"]["net.pc_head.weight"])
    assert torch.equal(before["state_dict"]["place.centres"], after["state_dict"]["place.centres"])


def test_hd_loss_start_step_follows_lightnings_step_count(compose_cfg, dataset_parquet, tmp_path):
    """With ``hd_loss_start_step=S`` the head-direction readout is first updated by step S (0-based), also across a
    resume: it stays at its initial weights through steps 0 … S-1 and moves at step S."""
    common = ["experiment=smoke", f"data.root={dataset_parquet}", *FAST, "trainer.limit_val_batches=0",
              "validate_after_fit=false", "model.weight_decay=0", "model.hd_loss_weight=1"]

    def hd_head(out, steps, start, *extra):
        train(compose_cfg(*common, f"trainer.max_steps={steps}", f"model.hd_loss_start_step={start}", *extra,
                          f"paths.output_dir={tmp_path / out}"))
        ck = torch.load(tmp_path / out / "checkpoints" / "last.ckpt", weights_only=False)
        return ck["state_dict"]["net.hd_head.weight"], ck["state_dict"]["net.pc_head.weight"]

    never, pc_never = hd_head("never", 3, 10**6)  # same seed, so the same initial weights in every run
    before, pc_before = hd_head("start3", 3, 3)  # steps 0, 1, 2: before the start
    assert torch.equal(before, never) and torch.equal(pc_before, pc_never)
    resumed, _ = hd_head("start3-resumed", 4, 3, f"ckpt_path={tmp_path / 'start3' / 'checkpoints' / 'last.ckpt'}")
    assert not torch.equal(resumed, never)  # step 3 counted it
    at2, _ = hd_head("start2", 3, 2)
    assert not torch.equal(at2, never)  # step 2 counted it


def test_a_copied_run_directory_resumes_into_its_own_last_ckpt(compose_cfg, dataset_parquet, tmp_path):
    import shutil

    common = ["experiment=smoke", f"data.root={dataset_parquet}", *FAST, "trainer.limit_val_batches=0",
              "validate_after_fit=false", "trainer.val_check_interval=4"]
    train(compose_cfg(*common, "trainer.max_steps=8", f"paths.output_dir={tmp_path / 'a'}"))
    shutil.copytree(tmp_path / "a", tmp_path / "b")
    ckpts = tmp_path / "b" / "checkpoints"
    train(compose_cfg(*common, "trainer.max_steps=16", f"ckpt_path={ckpts / 'last.ckpt'}",
                      f"paths.output_dir={tmp_path / 'b'}"))
    # the periodic saves went to last.ckpt itself, not to last-v1.ckpt beside a stale last.ckpt
    assert sorted(p.name for p in ckpts.glob("last*")) == ["last.ckpt"]
    assert torch.load(ckpts / "last.ckpt", weights_only=False)["global_step"] == 16
    assert (ckpts / "step_00000012.ckpt").is_file()


def test_a_run_resumed_in_its_own_directory_keeps_its_earlier_csv_rows(compose_cfg, dataset_parquet, tmp_path):
    """Resumed from step 4 of an 8-step log: rows 0-3 kept, 4-7 logged again (once each), 8-11 added; losses equal
    to the uninterrupted run's (Lightning's own CSVLogger deleted the file, leaving only steps 4-11)."""
    common = ["experiment=smoke", f"data.root={dataset_parquet}", *FAST, "trainer.limit_val_batches=0",
              "validate_after_fit=false", "trainer.val_check_interval=4", "trainer.log_every_n_steps=1"]
    train(compose_cfg(*common, "trainer.max_steps=12", f"paths.output_dir={tmp_path / 'full'}"))
    train(compose_cfg(*common, "trainer.max_steps=8", f"paths.output_dir={tmp_path / 'a'}"))
    train(compose_cfg(*common, "trainer.max_steps=12", f"ckpt_path={tmp_path / 'a' / 'checkpoints' / 'step_00000004.ckpt'}",
                      f"paths.output_dir={tmp_path / 'a'}"))
    steps = [int(r["step"]) for r in _rows(tmp_path / "a") if r.get("train/loss")]
    assert steps == list(range(12))
    assert _train_losses(tmp_path / "a") == _train_losses(tmp_path / "full")
    # from the last.ckpt written after fit, at an epoch's end (32 trajectories at batch 8): Lightning's restore
    # counted one logging step too many there, so every row of the resumed run was one step late
    val = [*common, "trainer.limit_val_batches=1"]
    train(compose_cfg(*val, "trainer.max_steps=12", f"paths.output_dir={tmp_path / 'full-val'}"))
    train(compose_cfg(*val, "trainer.max_steps=8", f"paths.output_dir={tmp_path / 'b'}"))
    train(compose_cfg(*val, "trainer.max_steps=12", f"ckpt_path={tmp_path / 'b' / 'checkpoints' / 'last.ckpt'}",
                      f"paths.output_dir={tmp_path / 'b'}"))
    rows, full = _rows(tmp_path / "b"), _rows(tmp_path / "full-val")
    assert [int(r["step"]) for r in rows if r.get("train/loss")] == list(range(12))
    assert _train_losses(tmp_path / "b") == _train_losses(tmp_path / "full-val")
    assert [r["step"] for r in rows if r.get("val/loss")] == [r["step"] for r in full if r.get("val/loss")]


@pytest.mark.slow
def test_overfits_a_tiny_dataset(compose_cfg, make_dataset, tmp_path):
    """16 training trajectories in one full batch: the KL divergence to the targets falls at least 4-fold."""
    from slgcm.data.manifest import read_manifest
    from slgcm.data.shards import read_shard
    from slgcm.training.build import build_parts

    root = make_dataset(n_train_shards=1, n_eval_shards=1, per_shard=16, T=20)
    cfg = compose_cfg("experiment=smoke", f"data.root={root}", *FAST, "trainer.max_steps=300", "optim.lr=1e-2",
                      "data.batch_size=16", "model.net.dropout=0.0", "cells.place.sigma_m=0.3",
                      "trainer.log_every_n_steps=1", "trainer.limit_val_batches=0", "validate_after_fit=false")
    train(cfg)
    rows = {int(r["step"]): r for r in _rows(tmp_path / "run") if r.get("train/loss")}
    # Entropy of the targets, computed independently from the centres (Eq. 1), bounds the CE from below.
    m = read_manifest(root)
    place, hd, _ = build_parts(cfg, m.extent)
    x = read_shard(m, m.split_shards("train")[0], ("target_pos", "target_hd"))

    def entropy(p):
        p = p.astype(np.float64)
        return float(-(p * np.log(np.clip(p, 1e-300, None))).sum(-1).mean())

    c = place.centres.numpy().astype(np.float64)
    d2 = ((x["target_pos"][..., None, :].astype(np.float64) - c) ** 2).sum(-1)
    g = np.exp(-(d2 - d2.min(-1, keepdims=True)) / (2 * 0.3**2))
    h_pc = entropy(g / g.sum(-1, keepdims=True))
    h_hd = entropy(hd.code(torch.as_tensor(x["target_hd"])).numpy())
    kl0 = float(rows[0]["train/loss_pc"]) - h_pc + float(rows[0]["train/loss_hd"]) - h_hd
    kl1 = float(rows[299]["train/loss_pc"]) - h_pc + float(rows[299]["train/loss_hd"]) - h_hd
    assert kl0 > 0 and kl1 > -1e-4
    assert kl1 < kl0 / 4, (kl0, kl1)


@pytest.mark.slow
@pytest.mark.faults
def test_ddp_on_two_cpu_processes(dataset_parquet, tmp_path):
    """``trainer=ddp_cpu``: two gloo ranks of one thread each, each on its own part of the data, in bf16-mixed
    where the CPU has bf16 LSTM kernels and in 32-true (one warning line, not one per rank) where it has not."""
    run = tmp_path / "ddp"
    p = _run(["experiment=smoke", "trainer=ddp_cpu", f"data.root={dataset_parquet}", f"hydra.run.dir={run}",
              "trainer.max_steps=4", "trainer.limit_val_batches=0", "validate_after_fit=false", *FAST], cwd=tmp_path)
    assert p.returncode == 0, p.stderr[-2000:]
    ckpt = torch.load(run / "checkpoints" / "last.ckpt", weights_only=False)
    assert ckpt["global_step"] == 4
    assert "MEMBER: 2/2" in p.stdout + p.stderr + (run / "train.log").read_text()  # the second rank joined
    trainer_cfg = ckpt["slgcm"]["config"]["trainer"]
    bf16 = cpu_bf16_lstm_supported()
    assert (trainer_cfg["accelerator"], trainer_cfg["devices"], trainer_cfg["strategy"], trainer_cfg["precision"]) == (
        "cpu", 2, "ddp", "bf16-mixed" if bf16 else "32-true")
    assert p.stderr.count("needs bf16 LSTM kernels") == (0 if bf16 else 1)


@pytest.mark.faults
def test_bf16_mixed_precision_on_cpu(compose_cfg, dataset_parquet, tmp_path, capsys):
    """bf16-mixed trains in bf16 where the CPU has bf16 LSTM kernels; elsewhere it falls back to 32-true with one
    warning line and gives exactly the losses of a 32-true run of the same seed."""
    common = ["experiment=smoke", f"data.root={dataset_parquet}", *FAST, "trainer.max_steps=3",
              "trainer.log_every_n_steps=1", "trainer.limit_val_batches=0", "validate_after_fit=false"]
    train(compose_cfg(*common, "trainer.precision=bf16-mixed", f"paths.output_dir={tmp_path / 'bf16'}"))
    warned = capsys.readouterr().err.count("needs bf16 LSTM kernels")
    losses = _train_losses(tmp_path / "bf16")
    assert sorted(losses) == [0, 1, 2] and all(np.isfinite(list(losses.values())))
    stored = torch.load(tmp_path / "bf16" / "checkpoints" / "last.ckpt", weights_only=False)["slgcm"]["config"]
    train(compose_cfg(*common, "trainer.precision=32-true", f"paths.output_dir={tmp_path / 'fp32'}"))
    fp32 = _train_losses(tmp_path / "fp32")
    if cpu_bf16_lstm_supported():
        assert warned == 0 and stored["trainer"]["precision"] == "bf16-mixed" and "precision_fallback" not in stored
        assert losses != fp32  # bf16 rounding changes the losses: the run really computed in bf16
        assert all(abs(losses[s] - fp32[s]) < 0.05 * fp32[s] for s in fp32)
    else:
        assert warned == 1 and stored["trainer"]["precision"] == "32-true"
        assert stored["precision_fallback"] == "bf16-mixed -> 32-true: no bf16 LSTM kernels on this CPU"
        assert losses == fp32


@pytest.mark.faults
def test_bf16_fallback_when_the_probe_says_no(compose_cfg, dataset_parquet, tmp_path, capsys, monkeypatch):
    """The fallback path on every machine: a CPU without bf16 LSTM kernels (the probe patched to say so)."""
    import slgcm.training.precision

    monkeypatch.setattr(slgcm.training.precision, "cpu_bf16_lstm_supported", lambda: False)
    train(compose_cfg("experiment=smoke", f"data.root={dataset_parquet}", *FAST, "trainer=ddp_cpu",
                      "trainer.devices=1", "trainer.strategy=auto", "trainer.max_steps=2",
                      "trainer.limit_val_batches=0", "validate_after_fit=false"))
    err = capsys.readouterr().err
    assert err.count("\n") >= 1 and err.count("slgcm-train: warning: trainer.precision=bf16-mixed needs bf16") == 1
    stored = torch.load(tmp_path / "run" / "checkpoints" / "last.ckpt", weights_only=False)["slgcm"]["config"]
    assert stored["trainer"]["precision"] == "32-true"


@pytest.mark.faults
def test_the_bf16_probe_agrees_with_the_cpu_flags():
    """An independent reading: CPUs with AVX512-BF16 or AMX run bf16 LSTMs; x86 CPUs without AVX512 do not."""
    try:
        flags = next(line for line in Path("/proc/cpuinfo").read_text().splitlines() if line.startswith("flags"))
    except (OSError, StopIteration):
        pytest.skip("no /proc/cpuinfo flags on this system")
    flags = set(flags.split(":", 1)[1].split())
    if flags & {"avx512_bf16", "amx_bf16"}:
        assert cpu_bf16_lstm_supported()
    elif "avx2" in flags and not any(f.startswith("avx512") for f in flags):
        assert not cpu_bf16_lstm_supported()
    else:
        pytest.skip(f"AVX512 without BF16 ({sorted(f for f in flags if f.startswith('avx512'))}): oneDNN decides")


@pytest.mark.parametrize("data", [["data.mode=memory"],
                                  ["data.mode=stream", "data.num_workers=2", "data.shuffle_shards=1"]],
                         ids=["memory", "stream-2-workers"])
def test_resume_mid_epoch_gives_the_losses_of_the_uninterrupted_run(compose_cfg, dataset_parquet, tmp_path, data):
    """32 trajectories at batch 8 are 4 batches per epoch: stopping at step 10 is in the middle of epoch 2.

    Before the fix, Lightning replayed the first batches of the epoch (and, with a fresh dropout stream, the masks
    of step 0), so the resumed losses differed from the uninterrupted run's from step 10 on.
    """
    common = ["experiment=smoke", f"data.root={dataset_parquet}", *FAST, "trainer.limit_val_batches=0",
              "validate_after_fit=false", "trainer.log_every_n_steps=1", "model.net.dropout=0.5", *data]
    train(compose_cfg(*common, "trainer.max_steps=20", f"paths.output_dir={tmp_path / 'full'}"))
    train(compose_cfg(*common, "trainer.max_steps=10", f"paths.output_dir={tmp_path / 'a'}"))
    last = tmp_path / "a" / "checkpoints" / "last.ckpt"
    train(compose_cfg(*common, "trainer.max_steps=20", f"ckpt_path={last}", f"paths.output_dir={tmp_path / 'b'}"))
    full, resumed = _train_losses(tmp_path / "full"), _train_losses(tmp_path / "b")
    assert sorted(resumed) == list(range(10, 20))
    assert [resumed[s] for s in range(10, 20)] == [full[s] for s in range(10, 20)]
