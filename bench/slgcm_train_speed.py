"""slgcm speed: training throughput against a plain fused ``nn.LSTM`` step, Parquet read rate, peak memory.

Every case runs in this process, round-robin (repetition r of every case before repetition r + 1 of any), and is
reported as trajectories/s (one trajectory = one batch element of T = 100 steps) and as a ratio to the baseline
measured in the same rounds, because the machine is shared and absolute rates drift.

Cases
-----
baseline     plain fused ``nn.LSTM(3→128)`` → Linear(256, no bias) → dropout 0.5 → heads 256 + 12, soft-target
             cross-entropy via ``log_softmax``, ``torch.optim.RMSprop``; zero initial state, random in-memory
             targets (stack-speed.md §2's step).
core         slgcm's step without Lightning: targets from the ensembles, initial state from the codes (Eqs. 3-4),
             ``GridCellNet``, loss, backward, value clipping, ``TFRMSProp``.
core_bf16    the same under ``torch.autocast("cpu", torch.bfloat16)`` (``trainer.precision=bf16-mixed``).
lightning    ``Trainer.fit`` from the real Hydra config on an in-memory Parquet dataset, steady state only
             (a callback times steps 10 … end); ``lightning_bf16`` with ``trainer.precision=bf16-mixed``.
ddp2_bf16    ``lightning_bf16`` as ``trainer=ddp_cpu`` does it: two DDP ranks (gloo) of one thread each, in a child
             process (Lightning launches the second rank), each rank on batch/2 so the global batch is the same.
             Small LSTM matrix products do not split well over two threads; two processes of one thread do.

Every case, the baseline included, runs after ``slgcm.training.runtime.tune_process()`` (subnormals flushed to zero, freed
memory kept in the heap), as ``slgcm-train`` does; ``--untuned`` leaves the process defaults, to measure what the
settings buy.

Usage: ``python bench/slgcm_train_speed.py [--threads 2] [--reps 5] [--seconds 1.5] [--probe-memory]``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

import numpy as np
import torch
from torch import nn

from slgcm.training.precision import cpu_bf16_lstm_supported

T = 100


def write_parquet_dataset(root: Path, n_shards: int = 10, per_shard: int = 2000, T: int = T, seed: int = 0) -> Path:
    """A random dataset following datasets/FORMAT.md (values are irrelevant to speed; the layout is not)."""
    import hashlib

    import pyarrow as pa
    import pyarrow.parquet as pq

    root.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    n_train = n_shards - max(1, n_shards // 5)
    shards = []
    for g in range(n_shards):
        split, index, count = ("train", g, n_train) if g < n_train else ("eval", g - n_train, n_shards - n_train)
        arrays = {
            "traj_id": np.arange(g * per_shard, (g + 1) * per_shard, dtype=np.int64),
            "init_pos": rng.uniform(-3.2, 3.2, (per_shard, 2)).astype(np.float32),
            "init_hd": rng.uniform(-np.pi, np.pi, per_shard).astype(np.float32),
            "target_pos": rng.uniform(-3.2, 3.2, (per_shard, T, 2)).astype(np.float32),
            "target_hd": rng.uniform(-np.pi, np.pi, (per_shard, T)).astype(np.float32),
            "ego_vel": rng.normal(size=(per_shard, T, 3)).astype(np.float32),
        }
        cols = {}
        for k, a in arrays.items():
            col = pa.array(a.reshape(-1))
            for d in reversed(a.shape[1:]):
                col = pa.FixedSizeListArray.from_arrays(col, d)
            cols[k] = col
        rel = f"{split}/{split}-{index:05d}-of-{count:05d}.parquet"
        (root / split).mkdir(exist_ok=True)
        pq.write_table(pa.table(cols), root / rel, compression="zstd", row_group_size=1000)
        shards.append({"split": split, "index": index, "global_index": g, "path": rel, "n_trajectories": per_shard,
                       "seed": seed, "sha256": hashlib.sha256((root / rel).read_bytes()).hexdigest()})
    fields = {"traj_id": [], "init_pos": [2], "init_hd": [], "target_pos": ["T", 2], "target_hd": ["T"],
              "ego_vel": ["T", 3]}
    manifest = {"schema_version": 1, "T": T, "dt": 0.1, "seed": seed, "format": "parquet",
                "arena": {"side_m": 6.4, "xmin": -3.2, "xmax": 3.2, "ymin": -3.2, "ymax": 3.2},
                "fields": {k: {"dtype": "float32", "shape": s} for k, s in fields.items()}, "shards": shards,
                "splits": {}}
    (root / "manifest.json").write_text(json.dumps(manifest))
    return root


def baseline_step(B: int):
    lstm = nn.LSTM(3, 128, batch_first=True)
    bott, drop = nn.Linear(128, 256, bias=False), nn.Dropout(0.5)
    pc, hd = nn.Linear(256, 256), nn.Linear(256, 12)
    params = [p for m in (lstm, bott, pc, hd) for p in m.parameters()]
    opt = torch.optim.RMSprop(params, lr=1e-5, alpha=0.9, momentum=0.9, eps=1e-10)
    x = torch.randn(B, T, 3)
    tp, th = torch.softmax(torch.randn(B, T, 256), -1), torch.softmax(torch.randn(B, T, 12), -1)

    def step():
        y, _ = lstm(x)
        z = drop(bott(y))
        loss = -(tp * torch.log_softmax(pc(z), -1)).sum(-1).mean() - (th * torch.log_softmax(hd(z), -1)).sum(-1).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()

    return step


def core_step(B: int, bf16: bool = False):
    from slgcm.model.cells import HeadDirectionCells, PlaceCells
    from slgcm.model.network import GridCellNet
    from slgcm.model.optim import TFRMSProp
    from slgcm.training.module import GridCellModule

    ext = [[-3.2, 3.2], [-3.2, 3.2]]
    m = GridCellModule(GridCellNet(256, 12), PlaceCells(256, 0.03, ext, seed=0), HeadDirectionCells(12, 20.0, seed=0),
                       partial(TFRMSProp, lr=1e-5))
    opt = m.optimizer_fn(m.parameters())
    g = torch.Generator().manual_seed(0)
    batch = {"ego_vel": torch.randn(B, T, 3, generator=g), "init_pos": torch.rand(B, 2, generator=g) * 6.4 - 3.2,
             "init_hd": torch.rand(B, generator=g) * 6.28 - 3.14,
             "target_pos": torch.rand(B, T, 2, generator=g) * 6.4 - 3.2,
             "target_hd": torch.rand(B, T, generator=g) * 6.28 - 3.14}
    m.train()

    def step():
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            loss = m.losses(batch, m.features(batch).readout_input)["loss"]
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_value_(m.parameters(), 1e-5)
        opt.step()

    return step


class _Timer:
    """Lightning callback recording the wall time of steps ``first`` … end."""

    def __init__(self, first: int):
        import lightning as L

        class CB(L.Callback):
            def on_train_batch_start(cb, trainer, *a):
                if trainer.global_step == first:
                    self.t0 = time.perf_counter()

            def on_train_end(cb, trainer, *a):
                self.t1, self.steps = time.perf_counter(), trainer.global_step - first

        self.cb = CB()


def lightning_run(data: Path, B: int, steps: int, precision: str = "32-true", out: Path | None = None,
                  devices: int = 1) -> float:
    """Steady-state trajectories/s of ``Trainer.fit`` from the real config (``devices`` > 1: DDP, B per rank)."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.utils import instantiate

    from slgcm.training.build import build_module
    from slgcm.training.train import config_dir

    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        cfg = compose("train", overrides=[
            *(["trainer=ddp_cpu", f"trainer.devices={devices}"] if devices > 1 else []),
            f"data.root={data}", f"data.batch_size={B}", "data.mode=memory", "optim=rmsprop_tf",
            "trainer.gradient_clip_val=1e-5", f"trainer.max_steps={steps}", "trainer.limit_val_batches=0",
            "trainer.enable_progress_bar=false", "trainer.enable_model_summary=false", "trainer.accelerator=cpu",
            f"trainer.precision={precision}", "trainer.enable_checkpointing=false", "logger=csv",
            f"paths.output_dir={out or tempfile.mkdtemp()}"])
    dm = instantiate(cfg.data)
    dm.load_split("train")
    module = build_module(cfg, dm.extent, run_config={})
    timer = _Timer(10)
    trainer = instantiate(cfg.trainer, callbacks=[timer.cb], logger=[instantiate(cfg.logger.csv)])
    trainer.fit(module, datamodule=dm)
    return timer.steps * B * devices / (timer.t1 - timer.t0)


def run_child(threads: int, kind: str, *args, env: dict | None = None, timeout: float | None = None) -> dict:
    """Run this script as ``--_child KIND ARGS`` in a fresh process and return the JSON of its last output line.

    A child measures what this process cannot: peak memory from a fresh start, or DDP, whose second rank Lightning
    launches by rerunning the command line."""
    cmd = [sys.executable, __file__, "--threads", str(threads), "--_child", kind, *map(str, args)]
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout)
    except subprocess.TimeoutExpired as e:
        raise RuntimeError(f"the {kind} child did not finish in {timeout} s: {' '.join(cmd)}") from e
    lines = out.stdout.strip().splitlines()
    if out.returncode or not lines:
        raise RuntimeError(f"the {kind} child failed (exit {out.returncode}):\n{out.stderr[-3000:]}")
    return json.loads(lines[-1])


def ddp_rate(data: Path, B: int, steps: int) -> float:
    """``lightning_bf16`` with ``trainer=ddp_cpu`` (two ranks of one thread each), global batch B, in a child."""
    env = {k: v for k, v in os.environ.items() if k != "OMP_NUM_THREADS"}  # Lightning then gives each rank 1 thread
    # (a timeout: a rendezvous that hangs would otherwise stop the whole benchmark)
    return run_child(1, "ddp", data, B // 2, steps, env=env, timeout=600)["rate"]


def probe_ddp(data: Path, B: int, steps: int) -> None:
    """Run in a child process (and, launched by Lightning, its second rank): print rank 0's rate."""
    precision = "bf16-mixed" if cpu_bf16_lstm_supported() else "32-true"  # as slgcm-train falls back
    r = lightning_run(data, B, steps, precision=precision, devices=2, out=data.parent / f"ddp-run-{B}")
    if os.environ.get("LOCAL_RANK", "0") == "0":
        print(json.dumps({"rate": r}))


def parquet_read_rate(data: Path) -> tuple[float, float]:
    """Trajectories/s of reading every train shard (all training fields) and of the memory-mode DataLoader."""
    from slgcm.data.datamodule import TrajectoryDataModule
    from slgcm.data.manifest import TRAINING_FIELDS, read_manifest
    from slgcm.data.shards import read_shard

    m = read_manifest(data)
    t = time.perf_counter()
    n = sum(len(read_shard(m, s, TRAINING_FIELDS)["ego_vel"]) for s in m.split_shards("train"))
    read = n / (time.perf_counter() - t)
    dm = TrajectoryDataModule(str(data), batch_size=64, mode="memory")
    dm.load_split("train")
    t = time.perf_counter()
    k = sum(len(b["ego_vel"]) for b in dm.train_dataloader())
    return read, k / (time.perf_counter() - t)


def rate(fn, B: int, seconds: float) -> float:
    fn()
    t, n = time.perf_counter(), 0
    while time.perf_counter() - t < seconds:
        fn()
        n += 1
    return n * B / (time.perf_counter() - t)


def peak_rss_mb() -> float:
    """This process's peak resident set (VmHWM). Unlike ru_maxrss it starts afresh at exec, not at the parent's peak."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def probe_memory(data: Path) -> None:
    """Run in a child process: peak RSS of training at batch 64, then of an export of the whole train split."""
    lightning_run(data, 64, 60)
    print(json.dumps({"train_b64_peak_rss_mb": round(peak_rss_mb())}))


def probe_export(data: Path, ckpt: Path) -> None:
    from slgcm.outputs.export import export_activations

    with tempfile.TemporaryDirectory() as d:
        export_activations(ckpt, data, Path(d) / "acts.h5", split="train", batch_size=500)
    print(json.dumps({"export_peak_rss_mb": round(peak_rss_mb())}))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=1.5)
    ap.add_argument("--batches", default="10,64")
    ap.add_argument("--probe-memory", action="store_true", help="also measure peak RSS in child processes")
    ap.add_argument("--no-ddp", action="store_true", help="skip the two-rank DDP case (ddp2_bf16)")
    ap.add_argument("--untuned", action="store_true",
                    help="keep the process defaults (no flush-to-zero, glibc's malloc thresholds)")
    ap.add_argument("--_child", nargs="*", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if not args.untuned:  # before the first tensor operation, as in slgcm-train
        from slgcm.training.runtime import tune_process

        tune_process()
    torch.set_num_threads(args.threads)
    if args._child:
        kind, data, *rest = args._child
        if kind == "ddp":
            probe_ddp(Path(data), int(rest[0]), int(rest[1]))
        elif kind == "train":
            probe_memory(Path(data))
        else:
            probe_export(Path(data), Path(rest[0]))
        return
    import logging

    logging.getLogger("lightning.pytorch").setLevel(logging.ERROR)
    with tempfile.TemporaryDirectory() as tmp:
        data = write_parquet_dataset(Path(tmp) / "ds")
        read, loader = parquet_read_rate(data)
        print(f"torch {torch.__version__}, {args.threads} threads, T = {T}, "
              f"process: {'defaults' if args.untuned else 'tune_process()'}")
        print(f"parquet read: {read:,.0f} trajectories/s (read_shard, all training fields); "
              f"memory-mode DataLoader at batch 64: {loader:,.0f} trajectories/s")
        bf16 = cpu_bf16_lstm_supported()
        if not bf16:
            print("bf16 cases skipped: this CPU has no bf16 LSTM kernels (AVX512-BF16/AMX); ddp2 runs in 32-true, "
                  "as slgcm-train's fallback does")
        ddp_name = "ddp2_bf16" if bf16 else "ddp2_fp32"
        for B in (int(b) for b in args.batches.split(",")):
            cases = {"baseline": baseline_step(B), "core": core_step(B)}
            if bf16:
                cases["core_bf16"] = core_step(B, bf16=True)
            ddp = not args.no_ddp and B % 2 == 0
            res = {k: [] for k in [*cases, "lightning", *(["lightning_bf16"] if bf16 else []),
                                   *([ddp_name] if ddp else [])]}
            for _ in range(args.reps):
                for k, fn in cases.items():
                    res[k].append(rate(fn, B, args.seconds))
                steps = 10 + max(20, int(args.seconds * res["core"][-1] / B))
                res["lightning"].append(lightning_run(data, B, steps))
                if bf16:
                    res["lightning_bf16"].append(lightning_run(data, B, steps, precision="bf16-mixed"))
                if ddp:  # half the batch per rank: twice the steps for about the same time
                    res[ddp_name].append(ddp_rate(data, B, 2 * steps))
            base = statistics.median(res["baseline"])
            for k, v in res.items():
                med = statistics.median(v)
                reps = ", ".join(f"{x:,.0f}" for x in v)
                print(f"batch {B:>3}  {k:<10} {med:>8,.0f} traj/s  ratio {med / base:4.2f}  (reps: {reps})")
        if args.probe_memory:
            print(json.dumps(run_child(args.threads, "train", data)))
            ckpt = Path(tmp) / "m.ckpt"
            _save_ckpt(data, ckpt)
            print(json.dumps(run_child(args.threads, "export", data, ckpt)), "(whole train split:",
                  f"{sum(s['n_trajectories'] for s in json.loads((data / 'manifest.json').read_text())['shards'] if s['split'] == 'train'):,} trajectories)")


def _save_ckpt(data: Path, ckpt: Path) -> None:
    """A checkpoint of an untrained full-size network, written by a 1-step run."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from slgcm.training.train import config_dir, train

    out = ckpt.parent / "run"
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        cfg = compose("train", overrides=[f"data.root={data}", "trainer.max_steps=1", "trainer.limit_val_batches=0",
                                          "trainer.enable_model_summary=false",
                                          "logger=none", "trainer.enable_progress_bar=false",
                                          "validate_after_fit=false", f"paths.output_dir={out}"])
    train(cfg)
    (out / "checkpoints" / "last.ckpt").rename(ckpt)


if __name__ == "__main__":
    main()
