"""Gridness throughput: gridstats.grid_scores (batched) against a straightforward per-map implementation.

Both compute the same definitions (NaN-aware SAC, 7 cubic-spline rotations with scipy.ndimage.rotate, 10
annuli, DeepMind ring correlation, best annulus), checked to agree before timing. The ratio is measured in
one process, so it holds on a noisy shared machine; absolute maps/s are only indicative.

Run: .venv/bin/python bench/gridstats_gridness.py [--quick]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from scipy import ndimage

import gridstats as gs
from gridstats.gridness import ANGLES


def per_map_scores(m):
    """One map at a time, written directly from the definitions (no batching, no precomputed operators)."""
    n = m.shape[0]
    sac = np.nan_to_num(gs.autocorrelograms(m))
    M = 2 * n - 1
    off = np.arange(M) - (n - 1)
    d = np.hypot(*np.meshgrid(off, off, indexing="ij"))
    rots = [ndimage.rotate(sac, a, reshape=False) for a in ANGLES]
    best60 = best90 = -np.inf
    for outer in np.linspace(0.4, 1.0, 10):
        mask = (d <= outer * n) & ~(d <= 0.2 * n)
        s = sac[mask]
        mean = s.mean()
        var = ((s - mean) ** 2).mean() + 1e-5
        c = {a: ((s - mean) * (r[mask] - mean)).mean() / var for a, r in zip(ANGLES, rots, strict=True)}
        best60 = max(best60, (c[60] + c[120]) / 2 - (c[30] + c[90] + c[150]) / 3)
        best90 = max(best90, c[90] - (c[45] + c[135]) / 2)
    return best60, best90


def maps_for(n, count, rng, holes):
    m = ndimage.gaussian_filter(rng.standard_normal((count, n, n)), (0, 1.5, 1.5))
    if holes:
        m[:, :2, :3] = np.nan  # a few unvisited bins, shared by all units as in maps from one trajectory
    return m


def rate(fn, count, repeats, clock=time.perf_counter):
    best = np.inf
    for _ in range(repeats):
        t = clock()
        fn()
        best = min(best, clock() - t)
    return count / best


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer maps (for a smoke run)")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"cores: {os.cpu_count()}, load average at start: {load:.1f}")
    for n, count, base_count, holes in ((32, 10_000, 200, False), (32, 10_000, 200, True),
                                        (64, 2_000, 40, False), (64, 2_000, 40, True)):  # fmt: skip
        if args.quick:
            count, base_count = count // 10, base_count // 4
        maps = maps_for(n, count, rng, holes)
        ref = np.array([per_map_scores(m) for m in maps[:5]])
        got = gs.grid_scores(maps[:5])
        assert np.allclose(ref[:, 0], got["score_60"], atol=1e-9) and np.allclose(ref[:, 1], got["score_90"], atol=1e-9)
        gs.grid_scores(maps[:64])  # build the cached operators outside the timing
        fast = rate(lambda m=maps: gs.grid_scores(m), count, 3)
        fast1 = rate(lambda m=maps: gs.grid_scores(m, workers=1), count, 3)
        cpu1 = rate(lambda m=maps: gs.grid_scores(m, workers=1), count, 3, time.process_time)
        base = rate(lambda m=maps[:base_count]: [per_map_scores(x) for x in m], base_count, 2)
        cpub = rate(lambda m=maps[:base_count]: [per_map_scores(x) for x in m], base_count, 2, time.process_time)
        what = "with 6 unvisited bins" if holes else "fully visited"
        print(f"{n}x{n} {what}: grid_scores {fast:,.0f} maps/s ({fast1:,.0f} on 1 thread, {cpu1:,.0f} per CPU-second); "
              f"per-map baseline {base:,.0f} maps/s ({cpub:,.0f} per CPU-second); ratio {fast / base:.0f}x")  # fmt: skip


if __name__ == "__main__":
    main()
