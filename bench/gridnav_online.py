"""The closed loop's network cost: gridnav's online steps against slgcm's batch forward pass, in one process.

Issue 18 aims at 1,000 network steps per second on one core for the online network (so that a 100-trial homing
condition takes minutes). This script writes the step function of a checkpoint (``slgcm-export --step-function``),
runs it one step at a time through ``gridnav.OnlineNetwork`` on a random egocentric walk, and runs the same
network's batch forward (``slgcm.outputs.export.run_network``) over trajectories of the same steps; both on one
thread, alternately, and prints the medians of each rate and their ratio.

Then the closed loop itself: ``--trials`` homing trials of ``gridnav.homing.run_trial`` (20 m outbound, default
odometry noise, the kinematic robot, the trained and the untrained network online, every estimator but the
readout), timed whole: environment steps, explorer, controller and the networks. Its rate is network steps
(both networks, outbound and homing) per second of the whole loop, against the batch forward of the same run.

    .venv/bin/python bench/gridnav_online.py CKPT [--steps 2000] [--batch 100] [--reps 5] [--trials 10]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from gridnav import OnlineNetwork
from slgcm.outputs.export import run_network
from slgcm.outputs.step_function import write_step_function
from slgcm.training.build import load_checkpoint


def walk(n: int, steps: int, dt: float, rng: np.random.Generator) -> np.ndarray:
    """(n, steps, 3) egocentric velocities of a random walk: 0-1 m/s forward, turns of at most 2 rad/s."""
    v = rng.uniform(0.0, 1.0, (n, steps))
    w = rng.uniform(-2.0, 2.0, (n, steps))
    return np.stack([v, np.sin(w * dt), np.cos(w * dt)], axis=-1).astype(np.float32)


def closed_loop(step_file: Path, ckpt: Path, trials: int) -> tuple[float, float]:
    """Network steps and environment steps per second of whole homing trials (one untimed trial first)."""
    from gridnav import DEFAULT_ENV
    from gridnav.arena import Arena
    from gridnav.env import homing_envs
    from gridnav.homing import Kit, Trial, run_trial

    net = OnlineNetwork(step_file)
    untrained = OnlineNetwork(write_step_function(ckpt, step_file.with_name("untrained.pt"), untrained_network=True))
    kit = Kit(net, untrained)
    arena = Arena.from_geometry(net.meta.geometry, net.meta.extent)
    settings, env, home_env = homing_envs(DEFAULT_ENV, {"backend": "kinematic", "dt_s": net.meta.dt_s}, 1.0)
    names = ("oracle", "odometry", "place", "untrained")

    def run(i: int) -> int:
        rows, paths = run_trial(Trial(i, 0, 20.0, "none", names, settings.speed_mps, settings.dt_s, copy_env=True),
                                kit, arena, env, home_env)
        return len(paths["outbound"]) - 1 + sum(r["homing_steps"] for r in rows)  # environment steps

    run(10**6)
    n0, u0, env_steps = net.total_steps, untrained.total_steps, 0
    t = time.perf_counter()
    for i in range(trials):
        env_steps += run(i)
    secs = time.perf_counter() - t
    env.close()
    home_env.close()
    return (net.total_steps - n0 + untrained.total_steps - u0) / secs, env_steps / secs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("ckpt", type=Path)
    ap.add_argument("--steps", type=int, default=2000, help="online steps per repetition")
    ap.add_argument("--batch", type=int, default=100, help="trajectories of --steps // 10 steps in the batch pass")
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--trials", type=int, default=10, help="closed-loop homing trials (20 m outbound)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    loaded = load_checkpoint(args.ckpt)
    dt = float(loaded.config["dataset"]["dt"])
    rng = np.random.default_rng(0)
    online_vel = walk(1, args.steps, dt, rng)[0]
    t_batch = max(1, args.steps // 10)
    block = {"ego_vel": walk(args.batch, t_batch, dt, rng), "init_pos": np.zeros((args.batch, 2), np.float32),
             "init_hd": np.zeros(args.batch, np.float32), "target_pos": np.zeros((args.batch, t_batch, 2), np.float32),
             "target_hd": np.zeros((args.batch, t_batch), np.float32), "traj_id": np.arange(args.batch)}
    with tempfile.TemporaryDirectory() as tmp:
        net = OnlineNetwork(write_step_function(loaded, Path(tmp) / "step.pt"))
        online, batch = [], []
        for _ in range(args.reps + 1):  # the first of each is a warm-up
            net.reset([0.0, 0.0], 0.0)
            t = time.perf_counter()
            for x in online_vel:
                net.step(x)
            online.append(args.steps / (time.perf_counter() - t))
            t = time.perf_counter()
            with torch.no_grad():
                run_network(loaded.net, loaded.place, loaded.hd, block)
            batch.append(args.batch * t_batch / (time.perf_counter() - t))
        loop_rate, env_rate = closed_loop(Path(tmp) / "step.pt", args.ckpt, args.trials)
    on, ba = statistics.median(online[1:]), statistics.median(batch[1:])
    print(f"network: {loaded.net.hidden_size if hasattr(loaded.net, 'hidden_size') else '?'} LSTM units, "
          f"{loaded.place.n_cells} place cells; one thread")
    print(f"online (gridnav.OnlineNetwork.step): {on:,.0f} steps/s (aim >= 1,000)")
    print(f"batch forward (run_network, {args.batch} x {t_batch} steps): {ba:,.0f} trajectory-steps/s")
    print(f"online / batch: {on / ba:.3f}")
    print(f"closed loop ({args.trials} homing trials, 20 m outbound, environment and controller included): "
          f"{loop_rate:,.0f} network steps/s (aim >= 1,000), {env_rate:,.0f} environment steps/s; "
          f"{loop_rate / ba:.3f} of the batch forward")


if __name__ == "__main__":
    main()
