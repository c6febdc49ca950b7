"""Arenas beyond the square: physics speed with obstacles against the empty square (same process, alternating
rounds), and containment and coverage over many trajectories per arena type.

- speed: trajectories per CPU second of one pybullet process in the square with four obstacles
  (``trajgen/HuskyObstacles-v0``), the circle and the rectangle, each as a ratio to the empty square measured in
  alternating rounds in this process (the aim: obstacles at least 0.8 of the square);
- containment: N physics trajectories per arena type (starts anywhere the robot fits), the least distance of the
  robot's centre from a wall face (it cannot be below the half-width, 0.2855 m, less a contact's give);
- coverage: the CV of the occupancy over the free bins of 10,000 kinematic trajectories per arena type (aim ≤ 0.3).

    python bench/trajgen_arenas.py [--speed N] [--containment N] [--quick]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from trajgen import ARENAS
from trajgen.arena import ArenaGeometry
from trajgen.backends import make_backend
from trajgen.config import EnvConfig, from_dict
from trajgen.dataset.manifest import free_bins
from trajgen.recorder import draw_episodes, record, record_kinematic

KINDS = {
    "square": {},
    "rectangle": ARENAS["trajgen/HuskyRectangle-v0"],
    "circle": ARENAS["trajgen/HuskyCircle-v0"],
    "obstacles": ARENAS["trajgen/HuskyObstacles-v0"],
    "polygon": {"shape": "polygon", "vertices": [[-3, -3], [3, -3], [3, 3], [0, 3], [0, 0], [-3, 0]],
                "walls": [{"start": [1.5, -3.0], "end": [1.5, -1.0], "thickness_m": 0.1}]},
}


def cpu_rate(cfg: EnvConfig, n: int, seed: int) -> float:
    """Physics trajectories per CPU second of this process."""
    backend = make_backend(cfg)
    draws = draw_episodes(np.random.default_rng(seed), n, cfg)
    c = time.process_time()
    for i in range(n):
        record(backend, draws[i : i + 1], cfg)
    rate = n / (time.process_time() - c)
    backend.close()
    return rate


def speed(n: int, rounds: int = 3) -> None:
    base = from_dict(EnvConfig, {})
    for kind in ("obstacles", "circle", "rectangle"):
        cfg = from_dict(EnvConfig, {"arena": KINDS[kind]})
        ratios = []
        for r in range(rounds):  # alternate, so drifts in the host's speed fall on both
            square = cpu_rate(base, n, seed=r)
            other = cpu_rate(cfg, n, seed=r)
            ratios.append(other / square)
        print(f"physics speed {kind:<10} / empty square: {np.median(ratios):.3f} "
              f"(rounds {', '.join(f'{x:.3f}' for x in ratios)}; last square {square:.1f}, {kind} {other:.1f} per CPU s)")


def containment(n: int) -> None:
    for kind, arena in KINDS.items():
        cfg = from_dict(EnvConfig, {"arena": arena, "start_region": "free"})
        g = ArenaGeometry.of(cfg)
        backend = make_backend(cfg)
        draws = draw_episodes(np.random.default_rng(1), n, cfg)
        least = np.inf
        for i in range(n):
            p = record(backend, draws[i : i + 1], cfg)["target_pos"][0].astype(np.float64)
            least = min(least, float(g.clearance(p[:, 0] + 1j * p[:, 1]).min()))
        backend.close()
        # a box body keeps its centre a half-width from a face, less what a contact gives (2 cm allowed)
        ok = least > cfg.robot.half_width_m - 0.02
        print(f"physics containment {kind:<10} {n} trajectories: least clearance of the centre {least:.4f} m "
              f"(half-width {cfg.robot.half_width_m} m); {'inside' if ok else 'CLOSER THAN THE BODY ALLOWS'}")


def coverage(n: int) -> None:
    for kind, arena in KINDS.items():
        cfg = from_dict(EnvConfig, {"arena": arena, "backend": "kinematic"})
        g = ArenaGeometry.of(cfg)
        p = record_kinematic(draw_episodes(np.random.default_rng(2), n, cfg), cfg)["target_pos"].reshape(-1, 2)
        p = p.astype(np.float64)
        (x0, x1), (y0, y1) = g.extent
        hw = cfg.robot.half_width_m
        ex, ey = np.linspace(x0 + hw, x1 - hw, 17), np.linspace(y0 + hw, y1 - hw, 17)
        counts, _, _ = np.histogram2d(p[:, 0], p[:, 1], bins=[ex, ey])
        free = free_bins(g, ex, ey)
        c = counts[free]
        least = float(g.clearance(p[:, 0] + 1j * p[:, 1]).min())
        print(f"kinematic {kind:<10} {n} trajectories (central starts): coverage CV {c.std() / c.mean():.3f} over "
              f"{free.sum()} free bins of 16x16; least clearance {least:.4f} m")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--speed", type=int, default=100, help="physics trajectories per arena and round")
    ap.add_argument("--containment", type=int, default=500, help="physics trajectories per arena type")
    ap.add_argument("--coverage", type=int, default=10_000, help="kinematic trajectories per arena type")
    ap.add_argument("--quick", action="store_true", help="10 / 20 / 1,000 instead")
    a = ap.parse_args()
    if a.quick:
        a.speed, a.containment, a.coverage = 10, 20, 1000
    speed(a.speed)
    coverage(a.coverage)
    containment(a.containment)


if __name__ == "__main__":
    main()
