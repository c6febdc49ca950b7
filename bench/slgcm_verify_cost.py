"""What verified reads cost: a split loaded with and without the sha256 check, in the same process.

slgcm checks each shard's sha256 against the manifest as it loads it (``data.verify=true``, the default) and
every block's values (finite, positions inside the arena) whatever ``verify`` says. This script writes a Parquet
dataset of random, incompressible values (so megabytes on disk are megabytes hashed), then loads the train split
alternately with ``verify=True`` and ``verify=False``, after one warm-up read so that both come from the page cache,
and prints the medians, their ratio and the hashing cost per megabyte. The value checks are timed on their own.

    .venv/bin/python bench/slgcm_verify_cost.py [--shards 10] [--per-shard 2000] [--reps 7]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from slgcm_train_speed import write_parquet_dataset

from slgcm.data.manifest import TRAINING_FIELDS, read_manifest
from slgcm.data.shards import check_values, read_shard


def load(m, shards, verify: bool) -> float:
    t = time.perf_counter()
    for s in shards:
        read_shard(m, s, TRAINING_FIELDS, verify=verify)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shards", type=int, default=10)
    ap.add_argument("--per-shard", type=int, default=2000)
    ap.add_argument("--reps", type=int, default=7)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        m = read_manifest(write_parquet_dataset(Path(tmp) / "ds", n_shards=args.shards, per_shard=args.per_shard))
        shards = m.split_shards("train")
        mb = sum(s.path.stat().st_size for s in shards) / 1e6
        load(m, shards, True)  # warm the page cache
        on, off = [], []
        for _ in range(args.reps):
            on.append(load(m, shards, True))
            off.append(load(m, shards, False))
        blocks = [read_shard(m, s, TRAINING_FIELDS, verify=False) for s in shards]
        t = time.perf_counter()
        for s, b in zip(shards, blocks, strict=True):
            check_values(m, s, b)
        checks = time.perf_counter() - t
        t_on, t_off = statistics.median(on), statistics.median(off)
        print(f"train split: {len(shards)} shards, {mb:.1f} MB, {sum(s.n_trajectories for s in shards):,} trajectories")
        print(f"verify=True  {t_on * 1e3:8.1f} ms   verify=False {t_off * 1e3:8.1f} ms   ratio {t_on / t_off:.2f}")
        print(f"sha256: {(t_on - t_off) / mb * 1e3:.2f} ms per MB ({(t_on - t_off) / mb * 300:.2f} s per 300 MB); "
              f"value checks: {checks / mb * 1e3:.2f} ms per MB ({100 * checks / t_off:.1f} % of an unverified load)")


if __name__ == "__main__":
    main()
