"""``gridnav``: the command line. ``gridnav info STEPFILE`` checks a step-function file and prints its header;
``gridnav home NETWORK... --out DIR`` runs the homing benchmark (docs/gridnav.md).

Bad input prints one line on stderr and exits with status 2.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from gridnav.errors import GridnavError

__all__ = ["main"]


def _info(path: str) -> None:
    from gridnav.stepfile import load_step_function

    _, meta = load_step_function(path)
    (x0, x1), (y0, y1) = meta.extent
    print(f"{path}: step function v{meta.version}, {meta.velocity_input} input ({meta.input_size}), "
          f"LSTM {meta.hidden_size}, linear layer {meta.bottleneck_size}, {len(meta.place_cell_centres)} place "
          f"cells, {len(meta.hd_directions)} head-direction cells, dt {meta.dt_s:g} s, arena x [{x0:g}, {x1:g}] "
          f"y [{y0:g}, {y1:g}] m, seed {meta.seed}, step {meta.global_step}")


def _floats(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None
    if not values or not all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(f"expected comma-separated finite numbers, got {text!r}")
    return values


def _names(text: str) -> tuple[str, ...]:
    return tuple(v.strip() for v in text.split(",") if v.strip() and v.strip() != "none")


def _home(args: argparse.Namespace) -> None:
    from pathlib import Path

    from gridnav.bundle import resolve_bundle
    from gridnav.drive import Homing
    from gridnav.readout import ReadoutTraining
    from gridnav.report import write_report
    from gridnav.run import HomeConfig, run_home

    out = Path(args.out)
    import json

    try:
        env_config = json.loads(args.env_config)
    except ValueError:
        raise GridnavError(f"expected --env-config as a JSON object, got {args.env_config!r}") from None
    if not isinstance(env_config, dict):
        raise GridnavError(f"expected --env-config as a JSON object, got {args.env_config!r}")
    config = HomeConfig(env_id=args.env, backend=args.backend, env_config=env_config, outbound_m=args.outbound, noise_scales=args.noise,
                        trials=args.trials, probes=args.probes, probe_outbound_m=args.probe_outbound,
                        probe_noise=args.probe_noise, seed=args.seed, workers=args.workers,
                        steer_heading=args.steer_heading,
                        homing=Homing(arrive_radius_m=args.arrive_radius, max_steps=args.max_steps),
                        readout=ReadoutTraining(steps=args.readout_steps, seed=args.seed))
    bundles = [resolve_bundle(p, out, data=args.data) for p in args.networks]
    path = run_home(config, bundles, out)
    rows = write_report(out, seed=args.seed)
    print(path)
    for r in rows:
        if r["probe"] == "none" and r["noise_scale"] == config.noise_scales[-1]:
            print(f"  noise {r['noise_scale']:g}x, {r['outbound_m']:g} m, {r['estimator']}: within 1 m "
                  f"{r['success_1m']:.0%}, final {r['final_median_m']:.2f} m (median)", file=sys.stderr)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="gridnav", description="the trained grid-cell network online")
    sub = parser.add_subparsers(dest="command", required=True)
    info = sub.add_parser("info", help="check a step-function file (slgcm-export --step-function) and print its "
                                       "header; exit 2 if it is not one this gridnav reads")
    info.add_argument("stepfile")
    home = sub.add_parser(
        "home", help="the homing benchmark: explore outbound, then home on each estimator's goal vector",
        description="Each trial draws a home, explores OUTBOUND metres of path with the network online on the "
                    "robot's odometry, then homes once per estimator (oracle, odometry, place, readout, untrained) "
                    "from the same outbound end, steering toward its goal vector until it is shorter than "
                    "--arrive-radius. Writes OUT/homing.parquet (one row per trial and estimator), summary.md with "
                    "95%% confidence intervals, and figures; an interrupted run resumes. Bad input: one line, exit 2.")
    home.add_argument("networks", nargs="+", metavar="NETWORK",
                      help="an export folder (step.pt, untrained.pt, acts.h5, scores.parquet), a step-function .pt, "
                           "or a checkpoint .ckpt (exported into OUT/networks/); one per training seed")
    home.add_argument("--out", required=True, help="output folder (resumed if it holds this run)")
    home.add_argument("--env", default="trajgen:trajgen/HuskySquare-v0",
                      help="Gymnasium id of the robot's environment (module:id imports the registering module)")
    home.add_argument("--backend", default="kinematic", choices=("kinematic", "physics"),
                      help="the environment's simulator (kinematic: about 5x faster)")
    home.add_argument("--env-config", default="{}",
                      help='more fields of the environment config as JSON, e.g. \'{"arena": {"side_m": 2.0}}\'')
    home.add_argument("--outbound", type=_floats, default=(5.0, 10.0, 20.0, 40.0),
                      help="outbound path lengths, m, comma-separated (default 5,10,20,40)")
    home.add_argument("--noise", type=_floats, default=(0.0, 1.0, 3.0),
                      help="odometry noise as multiples of the environment's default (default 0,1,3)")
    home.add_argument("--trials", type=int, default=100, help="trials per condition (default 100)")
    home.add_argument("--probes", type=_names, default=(),
                      help="also run probes: fake_goal,lesion_top,lesion_random (default none)")
    home.add_argument("--probe-outbound", type=float, default=20.0, help="outbound length of the probes, m")
    home.add_argument("--probe-noise", type=float, default=1.0, help="noise scale of the probes")
    home.add_argument("--data", help="dataset folder to export acts.h5 and scores.parquet from, for checkpoints")
    home.add_argument("--arrive-radius", type=float, default=0.3,
                      help="stop when the estimated goal vector is shorter than this, m (default 0.3)")
    home.add_argument("--max-steps", type=int, default=300, help="give up homing after this many steps")
    home.add_argument("--steer-heading", default="auto", choices=("auto", "network", "odometry"),
                      help="what place, readout and untrained steer by: the network's decoded heading, the "
                           "odometry's, or auto (the odometry's for a network given its heading, else the network's)")
    home.add_argument("--readout-steps", type=int, default=3000, help="Adam steps of the readout's training")
    home.add_argument("--seed", type=int, default=0, help="seeds the trials, the readout and the random lesion")
    home.add_argument("--workers", type=int, default=1, help="conditions run at once, one process and core each")
    args = parser.parse_args(argv)
    try:
        if args.command == "info":
            _info(args.stepfile)
        elif args.command == "home":
            _home(args)
    except GridnavError as exc:
        print(f"gridnav: error: {' '.join(str(exc).split())}", file=sys.stderr)
        raise SystemExit(exc.exit_code) from None


if __name__ == "__main__":
    main()
