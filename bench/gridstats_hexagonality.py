"""`gridstats.hexagonality` on 256 SACs of 32 x 32 maps: the batched path against a per-map brute force.

The brute force samples each circle of the ring with ``ndimage.map_coordinates`` at 720 angles and takes a
plain DFT (as tests/gridstats/test_hexagonality.py does); both give the fraction of ring variance at orders
1..8. Prints the times, the largest difference, and the shares of hexagon/stripe blends.

Run: .venv/bin/python bench/gridstats_hexagonality.py [--units 256] [--repeats 3]
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
from scipy import ndimage

import gridstats as gs
from gridstats.hexagonality import circle_radii


def waves(angles_deg, lam=9.0, n=32):
    y, x = np.mgrid[0:n, 0:n].astype(np.float64)
    k = 2 * np.pi / lam
    return sum(np.cos(k * (np.cos(a) * x + np.sin(a) * y)) for a in np.radians(angles_deg))


def brute_force(sac, inner=0.2, outer=1.0, n_angles=720):
    n = (sac.shape[-1] + 1) // 2
    radii = circle_radii(n, inner)
    th = 2 * np.pi * np.arange(n_angles) / n_angles
    num, den = np.zeros(8), 0.0
    s = np.nan_to_num(sac)
    for r in radii[radii <= outer * n]:
        v = ndimage.map_coordinates(s, [n - 1 + r * np.sin(th), n - 1 + r * np.cos(th)], order=1, mode="grid-constant")
        den += r * v.var()
        for m in range(1, 9):
            num[m - 1] += r * 2 * (np.mean(v * np.cos(m * th)) ** 2 + np.mean(v * np.sin(m * th)) ** 2)
    return num / den


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--units", type=int, default=256)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    base = [waves([10, 70, 130]), waves([10, 100]), waves([10])]
    maps = np.stack([base[i % 3] + 0.5 * rng.standard_normal((32, 32)) for i in range(args.units)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sac = gs.autocorrelograms(maps)
    gs.hexagonality(sac[:4])
    fast = min(_timed(lambda: gs.hexagonality(sac)) for _ in range(args.repeats))
    k = min(16, args.units)
    t0 = time.perf_counter()
    slow = np.stack([brute_force(s) for s in sac[:k]])
    per_map = (time.perf_counter() - t0) / k
    diff = np.abs(gs.hexagonality(sac[:k])["power"] - slow).max()
    print(f"batched: {fast:.3f} s for {args.units} units ({1e3 * fast / args.units:.2f} ms/unit); "
          f"brute force: {1e3 * per_map:.1f} ms/unit ({per_map * args.units / fast:.0f}x); max difference {diff:.1e}")
    for a in (0.0, 0.25, 0.5, 1.0, 2.0):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            h = gs.hexagonality(gs.autocorrelograms(base[0] + a * waves([10])))
        print(f"hexagon + {a:.2f} x its 10-degree wave: share {float(h['share']):.3f}, p2 {float(h['p2']):.3f}")


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
