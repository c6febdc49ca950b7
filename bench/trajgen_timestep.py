"""Validate the physics timestep and solver defaults against a 1/240 s reference.

The same 100-step command sequences (uniform random actions, 0.2 s each) are driven from the same start in an
arena large enough that no wall is reached, at several physics timesteps and solver settings. Printed: the
position difference from the 1/240 s run of the same engine settings after 1 s, 4 s and 20 s (RMS over
trajectories), the mean achieved speed and |yaw rate|, and the speed of each setting relative to the reference.
Differences grow with time because heading errors integrate (the walk is chaotic): the 1/240 s runs with the
naive and the default solver settings differ as much, which is why short horizons are reported too.

    python bench/trajgen_timestep.py [--n 12]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from trajgen.backends import make_backend
from trajgen.config import ArenaConfig, EnvConfig, PhysicsConfig
from trajgen.recorder import EpisodeDraws, record


def drive(cfg: EnvConfig, proposals: np.ndarray):
    n = len(proposals)
    draws = EpisodeDraws(np.zeros((n, 2)), np.zeros(n), proposals, None)
    backend = make_backend(cfg)
    t = time.process_time()
    parts = [record(backend, draws[i : i + 1], cfg) for i in range(n)]
    rate = n / (time.process_time() - t)  # per CPU second: robust on a shared machine
    backend.close()
    f = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    return f, rate


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=12, help="trajectories per setting")
    args = ap.parse_args()
    # a 60 m arena and a policy margin of 0: pure random steering, no wall ever near
    base = EnvConfig(arena=ArenaConfig(side_m=60.0))
    base = dataclasses.replace(base, policy=dataclasses.replace(base.policy, margin_m=0.0))
    proposals = np.random.default_rng(1).integers(0, 7, (args.n, base.n_steps)).astype(np.int8)
    settings = {
        "naive 1/240, 50 iters, unmerged": PhysicsConfig(timestep_s=1 / 240, solver_iterations=50, merge_fixed_links=False),
        "1/240, 5 iters, merged": PhysicsConfig(timestep_s=1 / 240),
        "1/120, 5 iters, merged": PhysicsConfig(timestep_s=1 / 120),
        "1/60, 5 iters, merged": PhysicsConfig(timestep_s=1 / 60),
        "1/30, 5 iters, merged (default)": PhysicsConfig(timestep_s=1 / 30),
        "1/25, 5 iters, merged": PhysicsConfig(timestep_s=1 / 25),
        "1/30, 10 iters, merged": PhysicsConfig(timestep_s=1 / 30, solver_iterations=10),
    }
    runs = {name: drive(dataclasses.replace(base, physics=p), proposals) for name, p in settings.items()}
    ref_same, ref_rate = runs["1/240, 5 iters, merged"]
    print(f"{'setting':<34} {'1 s':>7} {'4 s':>7} {'20 s':>7}   {'speed':>6} {'|yaw|':>6}  {'rate':>6}  ratio")
    print(f"{'':<34} {'RMS position difference (m)':>23}   {'m/s':>6} {'rad/s':>6}  {'/CPU s':>6}")
    for name, (f, rate) in runs.items():
        d = np.linalg.norm(f["target_pos"] - ref_same["target_pos"], axis=-1)
        rms = [np.sqrt(np.mean(d[:, k - 1] ** 2)) for k in (5, 20, 100)]
        print(
            f"{name:<34} {rms[0]:7.4f} {rms[1]:7.4f} {rms[2]:7.3f}   {np.mean(f['lin_vel']):6.3f} "
            f"{np.mean(np.abs(f['ang_vel'])):6.3f}  {rate:6.1f}  {rate / ref_rate:5.1f}x"
        )
    path = np.mean(np.sum(np.abs(ref_same["lin_vel"]) * base.dt_s, axis=1))
    print(f"reference path length over 20 s: {path:.2f} m; mean |commanded yaw rate| "
          f"{np.mean(np.abs(-2.25 + 0.75 * proposals)):.3f} rad/s")


if __name__ == "__main__":
    main()
