#!/usr/bin/env python
"""Overlay several experiment runs in one figure: position decoding error versus time step (slgcm-eval's
``eval/decoding_error.csv``) and, where a run has one, units above the null versus training step
(``gridness_curve.csv`` from ``scripts/gridness_curve.py``).

    python scripts/compare_runs.py --out FIGURE.png RUN_DIR[=LABEL] [RUN_DIR[=LABEL] ...]

The label defaults to the run directory's name. Used for the comparison figures of docs/results.md.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
from pathlib import Path


def _read(path: Path) -> dict[str, list[float]]:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return {k: [float(r[k]) for r in rows] for k in rows[0]} if rows else {}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="run directories, each optionally =LABEL")
    ap.add_argument("--out", type=Path, required=True, help="figure to write (.png or .pdf)")
    args = ap.parse_args(argv)
    runs = []
    for spec in args.runs:
        path, _, label = spec.partition("=")
        run = Path(path)
        if not (run / "eval" / "decoding_error.csv").is_file():
            print(f"compare_runs: error: expected {run}/eval/decoding_error.csv (run slgcm-eval), got none",
                  file=sys.stderr)  # fmt: skip
            return 2
        runs.append((run, label or run.name))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = [(run / "gridness_curve.csv", label) for run, label in runs if (run / "gridness_curve.csv").is_file()]
    fig, axes = plt.subplots(1, 2 if curves else 1, figsize=(11 if curves else 5.5, 3.6), squeeze=False)
    ax = axes[0, 0]
    for run, label in runs:
        d = _read(run / "eval" / "decoding_error.csv")
        ax.plot(d["step"], d["pos_err_cm"], label=label)
    ax.set(xlabel="time step within the trajectory (dt = 0.2 s)", ylabel="position decoding error (cm)",
           title="path integration on the eval split")  # fmt: skip
    ax.legend(fontsize=8)
    if curves:
        ax = axes[0, 1]
        for path, label in curves:
            d = _read(path)
            ax.plot(d["step"], d["n_above_null"], "o-", label=label)
        ax.set(xlabel="optimiser step", ylabel="linear units above the untrained p95",
               title="grid-like units versus training")  # fmt: skip
        ax.legend(fontsize=8)
    fig.tight_layout()
    tmp = args.out.with_name(f".{args.out.stem}.tmp-{os.getpid()}{args.out.suffix}")
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    os.replace(tmp, args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
