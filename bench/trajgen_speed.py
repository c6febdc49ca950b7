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
import resource
import tempfile
import time
from pathlib import Path

import numpy as np

from trajgen.config import EnvConfig, GenerationConfig, PhysicsConfig
from trajgen.dataset import generate
from trajgen.recorder import draw_episodes, make_backend, record


def physics_rate(cfg: EnvConfig, n: int) -> float:
    backend = make_backend(cfg)
    draws = draw_episodes(np.random.default_rng(0), n, cfg)
    t = time.perf_counter()
    for i in range(n):
        record(backend, draws[i : i + 1], cfg)
    rate = n / (time.perf_counter() - t)
    backend.close()
    return rate


def kinematic_rate(n: int, repeats: int = 3) -> float:
    cfg = EnvConfig(backend="kinematic")
    draws = draw_episodes(np.random.default_rng(0), n, cfg)
    best = 0.0
    for _ in range(repeats):
        t = time.perf_counter()
        record(make_backend(cfg, n), draws, cfg)
        best = max(best, n / (time.perf_counter() - t))
    return best


def dataset_rate(cfg: GenerationConfig, workers: int) -> tuple[float, float]:
    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        generate(cfg, Path(d) / "ds", workers=workers)
        el = time.perf_counter() - t
        size = sum(p.stat().st_size for p in (Path(d) / "ds").rglob("*.parquet"))
    return cfg.n_shards * cfg.per_shard / el, size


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
    r_default = physics_rate(default, n)
    r_naive = physics_rate(naive, max(4, n // 6))
    print(f"physics, 1 core, default (1/30 s, 10 iters, merged): {r_default:7.1f} trajectories/s of 100 steps")
    print(f"physics, 1 core, naive (1/240 s, 50 iters, unmerged): {r_naive:7.1f} trajectories/s   ratio {r_default / r_naive:.1f}x")

    gen = GenerationConfig(n_shards=4, per_shard=n // 2)
    one, _ = dataset_rate(gen, 1)
    two, size = dataset_rate(gen, 2)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"physics dataset, 1 worker:  {one:7.1f} trajectories/s (incl. writing)")
    print(f"physics dataset, 2 workers: {two:7.1f} trajectories/s   scaling {two / one:.2f}x on 2 workers")
    print(f"Parquet size: {size / (gen.n_shards * gen.per_shard) / 1e3:.2f} kB per trajectory")
    print(f"peak RSS of a worker process: {kids:.0f} MB; of this process: "
          f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")

    k = kinematic_rate(20_000)
    kgen, ksize = dataset_rate(GenerationConfig(env=EnvConfig(backend="kinematic"), n_shards=4, per_shard=20_000), 1)
    print(f"kinematic, 1 core, stepping 20k at once: {k:9.0f} trajectories/s   ratio to physics default {k / r_default:.0f}x")
    print(f"kinematic dataset, 1 worker (4 shards x 20k, Parquet): {kgen:9.0f} trajectories/s")


if __name__ == "__main__":
    main()
