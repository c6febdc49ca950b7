"""Generation speed and memory of trajgen, with ratios against baselines measured in the same process.

- physics: trajectories/s on one core at the default settings, and the naive setup (1/240 s physics, pybullet's
  50 solver iterations, unmerged URDF) as the baseline ratio;
- scaling: a dataset written with 2 worker processes against 1;
- kinematic: trajectories/s of the vectorised backend (stepping only, and writing Parquet shards);
- memory: peak resident set size of the generation workers.

    python bench/trajgen_speed.py [--physics N] [--quick]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import resource
import tempfile
import time
from pathlib import Path

import numpy as np

from trajgen.backends import make_backend
from trajgen.config import EnvConfig, GenerationConfig, PhysicsConfig
from trajgen.dataset import generate
from trajgen.recorder import draw_episodes, record


def physics_rate(cfg: EnvConfig, n: int) -> tuple[float, float]:
    """Trajectories per wall-clock second and per CPU second of this process (robust on a loaded machine)."""
    backend = make_backend(cfg)
    draws = draw_episodes(np.random.default_rng(0), n, cfg)
    t, c = time.perf_counter(), time.process_time()
    for i in range(n):
        record(backend, draws[i : i + 1], cfg)
    wall, cpu = time.perf_counter() - t, time.process_time() - c
    backend.close()
    return n / wall, n / cpu


def kinematic_rate(n: int, repeats: int = 3) -> tuple[float, float]:
    """Best of ``repeats``: trajectories per wall second and per CPU second."""
    cfg = EnvConfig(backend="kinematic")
    draws = draw_episodes(np.random.default_rng(0), n, cfg)
    wall = cpu = 0.0
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        record(make_backend(cfg, n), draws, cfg)
        wall = max(wall, n / (time.perf_counter() - t))
        cpu = max(cpu, n / (time.process_time() - c))
    return wall, cpu


def _cpu_seconds() -> float:
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def dataset_rate(cfg: GenerationConfig, workers: int) -> tuple[float, float, float]:
    """Trajectories per wall second, per CPU second (all processes), and bytes written."""
    with tempfile.TemporaryDirectory() as d:
        t, c = time.perf_counter(), _cpu_seconds()
        generate(cfg, Path(d) / "ds", workers=workers)
        wall, cpu = time.perf_counter() - t, _cpu_seconds() - c
        size = sum(p.stat().st_size for p in (Path(d) / "ds").rglob("*.parquet"))
    n = cfg.n_shards * cfg.per_shard
    return n / wall, n / cpu, size


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--physics", type=int, default=60, help="physics trajectories per measurement")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    n = 20 if args.quick else args.physics
    default = EnvConfig()
    naive = dataclasses.replace(
        default, physics=PhysicsConfig(timestep_s=1 / 240, solver_iterations=50, merge_fixed_links=False)
    )
    (w_default, c_default), (w_naive, c_naive) = physics_rate(default, n), physics_rate(naive, max(4, n // 6))
    print(f"load average at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print("physics, 1 process, 100-step trajectories      per wall s   per CPU s")
    print(f"  default (1/30 s, 5 iters, merged):          {w_default:9.1f}  {c_default:9.1f}")
    print(f"  naive (1/240 s, 50 iters, unmerged):        {w_naive:9.1f}  {c_naive:9.1f}"
          f"   ratio default/naive {c_default / c_naive:.1f}x (CPU)")

    gen = GenerationConfig(n_shards=4, per_shard=n // 2)
    w1, c1, _ = dataset_rate(gen, 1)
    w2, c2, size = dataset_rate(gen, 2)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"physics dataset incl. writing, 1 worker:     {w1:9.1f}  {c1:9.1f}")
    print(f"physics dataset incl. writing, 2 workers:    {w2:9.1f}  {c2:9.1f}   wall-clock scaling {w2 / w1:.2f}x")
    print(f"Parquet size: {size / (gen.n_shards * gen.per_shard) / 1e3:.2f} kB per trajectory")
    print(f"peak RSS of a worker process: {kids:.0f} MB; of this process: "
          f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")

    k, kc = kinematic_rate(4096, repeats=7)
    kin = GenerationConfig(env=EnvConfig(backend="kinematic"), n_shards=4, per_shard=20_000)
    kw1, kc1, _ = dataset_rate(kin, 1)
    kw2, kc2, _ = dataset_rate(kin, 2)
    print(f"kinematic, 1 process, stepping 4096 at once: {k:9.0f}  {kc:9.0f}   ratio to physics {kc / c_default:.0f}x (CPU)")
    print(f"kinematic dataset (4 shards x 20k, Parquet), 1 worker:  {kw1:9.0f}  {kc1:9.0f}")
    print(f"kinematic dataset (4 shards x 20k, Parquet), 2 workers: {kw2:9.0f}  {kc2:9.0f}")


if __name__ == "__main__":
    main()
