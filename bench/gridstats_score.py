"""End-to-end `gridstats score` on 256 units x 1,000,000 samples: wall time and peak memory.

Writes a synthetic float32 .npz (about 1 GB, in a temporary directory), then runs the command in a fresh
process under /usr/bin/time (peak resident memory), and, in this process, compares ``gridstats.score`` with
a per-unit pipeline (binned_statistic_2d rate map per unit, then the per-map gridness of
bench/gridstats_gridness.py) on a subset of units.

Run: .venv/bin/python bench/gridstats_score.py [--samples 1000000] [--units 256]
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy import stats

import gridstats as gs

sys.path.insert(0, str(Path(__file__).parent))
from gridstats_gridness import per_map_scores  # noqa: E402


def synthetic(T, U, rng):
    # Random walk in the model's 6.4 m arena; hexagonal grids, plus noise, in float32.
    theta = np.cumsum(rng.normal(0, 0.3, T))
    p = np.cumsum(0.02 * np.stack([np.cos(theta), np.sin(theta)], 1), axis=0)
    pos = (np.abs(np.mod(p + 3.2, 12.8) - 6.4) - 3.2).astype(np.float32)
    act = np.empty((T, U), dtype=np.float32)
    k = 4 * np.pi / (np.sqrt(3) * rng.uniform(1.0, 2.5, U))
    for u0 in range(0, U, 32):
        sl = slice(u0, u0 + 32)
        acc = np.zeros((T, min(32, U - u0)), dtype=np.float32)
        for j in range(3):
            a = np.radians(30 + 60 * j) + rng.uniform(0, np.pi / 3, acc.shape[1])
            acc += np.cos(k[sl] * (np.cos(a) * pos[:, :1] + np.sin(a) * pos[:, 1:]))
        act[:, sl] = acc
    act += rng.standard_normal((T, U), dtype=np.float32)
    return pos, np.mod(theta, 2 * np.pi).astype(np.float32), act


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=1_000_000)
    ap.add_argument("--units", type=int, default=256)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    pos, hd, act = synthetic(args.samples, args.units, rng)
    ext = ((-3.2, 3.2), (-3.2, 3.2))
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "acts.npz"
        np.savez(path, activations=act, positions=pos, headings=hd, extent=np.array(ext))
        exe = Path(sys.executable).parent / "gridstats"
        cmd = ["/usr/bin/time", "-v", str(exe), "score", str(path), "--out", str(Path(d) / "s.parquet")]
        t = time.perf_counter()
        r = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t
        rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", r.stderr).group(1)) / 1024**2
        print(f"`gridstats score` {args.units} units x {args.samples:,} samples: {wall:.2f} s wall "
              f"(process start and file read included), peak RSS {rss:.2f} GiB; exit {r.returncode}")  # fmt: skip
    t = time.perf_counter()
    table = gs.score(pos, hd, act, extent=ext)
    fast = time.perf_counter() - t
    print(f"gridstats.score in-process: {fast:.2f} s ({table.num_rows} units)")
    # Per-unit pipeline on a subset, scaled to all units.
    sub = min(8, args.units)
    t = time.perf_counter()
    for u in range(sub):
        m = stats.binned_statistic_2d(pos[:, 0], pos[:, 1], act[:, u], "mean", bins=32, range=ext).statistic.T
        per_map_scores(m)
    slow = (time.perf_counter() - t) / sub * args.units
    print(f"per-unit pipeline (ratemap + gridness only), scaled from {sub} units: {slow:.1f} s; "
          f"ratio {slow / fast:.0f}x")  # fmt: skip


if __name__ == "__main__":
    main()
