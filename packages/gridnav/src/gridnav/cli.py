"""``gridnav``: the command line. So far ``gridnav info STEPFILE``, which checks a step-function file and prints
its header; homing (``gridnav home``) follows (docs/gridnav.md).

Bad input prints one line on stderr and exits with status 2.
"""

from __future__ import annotations

import argparse
import sys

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


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="gridnav", description="the trained grid-cell network online")
    sub = parser.add_subparsers(dest="command", required=True)
    info = sub.add_parser("info", help="check a step-function file (slgcm-export --step-function) and print its "
                                       "header; exit 2 if it is not one this gridnav reads")
    info.add_argument("stepfile")
    args = parser.parse_args(argv)
    try:
        if args.command == "info":
            _info(args.stepfile)
    except GridnavError as exc:
        print(f"gridnav: error: {' '.join(str(exc).split())}", file=sys.stderr)
        raise SystemExit(exc.exit_code) from None


if __name__ == "__main__":
    main()
