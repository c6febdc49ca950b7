"""Occupancy uniformity (coefficient of variation over bins of the reachable square) of the motion policy.

Prints, for the kinematic and the physics backends at the default settings, the CV of the occupancy histogram,
the extreme bins relative to the mean, the share of samples within 0.5 m of a wall, the share of steps with a
wall contact (physics), and the same for the policy without its wall override, as the baseline.

    python bench/trajgen_coverage.py [--physics N] [--kinematic N]
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from trajgen.backends import make_backend
from trajgen.config import EnvConfig, PolicyConfig
from trajgen.dataset.manifest import occupancy_coverage
from trajgen.recorder import draw_episodes, record


def run(cfg: EnvConfig, n: int, seed: int = 0):
    draws = draw_episodes(np.random.default_rng(seed), n, cfg)
    if cfg.backend == "kinematic":
        return record(make_backend(cfg, n), draws, cfg), None
    backend = make_backend(cfg)
    parts, contacts = [], 0
    step = backend.step

    def counting_step(v, w):  # count steps that end in contact with a wall
        nonlocal contacts
        step(v, w)
        contacts += backend.wall_contacts() > 0

    backend.step = counting_step  # type: ignore[method-assign]  # counting wrapper on this one instance
    for i in range(n):
        parts.append(record(backend, draws[i : i + 1], cfg))
    backend.close()
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}, contacts / (n * cfg.n_steps)


def report(name: str, cfg: EnvConfig, n: int):
    fields, contact_share = run(cfg, n)
    half = cfg.arena.half_m - cfg.robot.half_width_m
    c = occupancy_coverage(fields["target_pos"], half_m=half, bins=16, arena_half_m=cfg.arena.half_m)
    extra = f"  steps in wall contact {100 * contact_share:.2f} %" if contact_share is not None else ""
    print(
        f"{name:<34} n={n:<6} CV {c['cv']:.3f}  min/mean {c['min_over_mean']:.2f}  max/mean {c['max_over_mean']:.2f}"
        f"  within 0.5 m of a wall {100 * c['fraction_near_wall']:.1f} %{extra}"
    )
    return c["cv"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kinematic", type=int, default=20_000)
    ap.add_argument("--physics", type=int, default=300)
    args = ap.parse_args()
    print("16x16 bins over the square the robot centre can reach (arena half-side minus half body width)")
    for backend, n in (("kinematic", args.kinematic), ("physics", args.physics)):
        cfg = EnvConfig(backend=backend)
        base = report(f"{backend}, no wall override", dataclasses.replace(cfg, policy=PolicyConfig(margin_m=0.0)), n)
        ours = report(f"{backend}, default policy", cfg, n)
        print(f"{'':<34} CV ratio no-override / default: {base / ours:.2f}")


if __name__ == "__main__":
    main()
