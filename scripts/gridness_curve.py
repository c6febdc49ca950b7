"""Gridness versus training time for one slgcm run, from its activation snapshots.

Scores every ``RUN/snapshots/step_*.npz`` with ``gridstats score`` (slgcm itself never imports gridstats), using
the step-0 snapshot (the untrained network) as the null file, plus ``RUN/target_null.h5`` (random mixtures of the
place-cell targets, written by scripts/experiment.sh) when there is one, and writes ``RUN/gridness_curve.csv`` and
``RUN/gridness_curve.png``. Per snapshot: the maximum 60° gridness over the linear units, the units whose
gridness beats the nulls' 95th percentiles (and the fixed bar 0.37), those above 0.8, the median
spacing (m, and as a fraction of the arena side) of the units above the null, the units classified grid, and the
eval decoding error logged nearest that step.

Usage: ``python scripts/gridness_curve.py RUN_DIR [--gridstats PATH]``.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

COLUMNS = ("step", "max_score_60", "n_above_null", "n_above_0.8", "median_spacing_m", "median_spacing_frac",
           "n_grid", "val_pos_err_cm")  # fmt: skip


def val_errors(run: Path) -> dict[int, float]:
    path = run / "csv" / "metrics.csv"
    if not path.is_file():
        return {}
    with open(path) as f:
        return {int(r["step"]): float(r["val/pos_err_cm"]) for r in csv.DictReader(f) if r.get("val/pos_err_cm")}


def nearest_error(errs: dict[int, float], step: int) -> float:
    """The error logged nearest ``step``, or NaN when none was logged within half the usual validation interval
    (the median gap between logged steps; at least 1 step, as validation is logged at the step before the weights
    a snapshot of step G holds): a log that starts later, e.g. of a run continued from a copy, must not lend its
    first value to every earlier snapshot."""
    if not errs:
        return float("nan")
    steps = np.array(sorted(errs))
    tol = max(1.0, float(np.median(np.diff(steps))) / 2) if steps.size > 1 else 1.0
    k = int(steps[np.argmin(np.abs(steps - step))])
    return errs[k] if abs(k - step) <= tol else float("nan")


def score(gridstats: str, snapshot: Path, nulls: list[Path], out: Path) -> dict[str, np.ndarray]:
    args = [a for n in nulls for a in ("--null", str(n))]
    p = subprocess.run([gridstats, "score", str(snapshot), *args, "--out", str(out)], capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"gridness_curve.py: error: gridstats score {snapshot.name} failed: {p.stderr.strip()[-300:]}")
    t = pq.read_table(out)
    return {k: np.asarray(t[k]) for k in t.column_names}


def curve(run: Path, gridstats: str) -> list[dict]:
    snaps = sorted((run / "snapshots").glob("step_*.npz"))
    null = run / "snapshots" / "step_00000000.npz"
    if not snaps or not null.is_file():
        sys.exit(f"gridness_curve.py: error: expected snapshots with a step-0 one in {run}/snapshots, got "
                 f"{len(snaps)}; train with callbacks.activation_snapshots.every_n_steps=K")
    # the target null (scripts/experiment.sh writes it beside the export) when the run has one
    target_null = run / "target_null.h5"
    nulls = [null, target_null] if target_null.is_file() else [null]
    with np.load(null) as z:
        ext = z["extent"]
    side = float(min(ext[0, 1] - ext[0, 0], ext[1, 1] - ext[1, 0]))
    errs = val_errors(run)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for snap in snaps:
            step = int(snap.stem.split("_")[1])
            c = score(gridstats, snap, nulls, Path(tmp) / f"{step}.parquet")
            s60 = c["score_60"].astype(np.float64)
            with np.errstate(invalid="ignore"):
                above = s60 >= c["grid_threshold"]
            med = float(np.nanmedian(c["spacing"][above])) if above.any() else float("nan")
            err = nearest_error(errs, step)
            rows.append({"step": step, "max_score_60": float(np.nanmax(s60)), "n_above_null": int(above.sum()),
                         "n_above_0.8": int((s60 > 0.8).sum()), "median_spacing_m": med,
                         "median_spacing_frac": med / side, "n_grid": int((c["class"] == "grid").sum()),
                         "val_pos_err_cm": err})  # fmt: skip
            print("  ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in rows[-1].items()))
    return rows


def plot(rows: list[dict], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = np.array([r["step"] for r in rows])
    fig, ax = plt.subplots(1, 3, figsize=(12, 3.2))
    ax[0].plot(s, [r["max_score_60"] for r in rows], "o-")
    ax[0].set(xlabel="optimiser step", ylabel="max 60° gridness")
    ax[1].plot(s, [r["n_above_null"] for r in rows], "o-", label="above the nulls' p95")
    ax[1].plot(s, [r["n_above_0.8"] for r in rows], "s-", label="above 0.8")
    ax[1].plot(s, [r["n_grid"] for r in rows], "^-", label="classified grid")
    ax[1].set(xlabel="optimiser step", ylabel="units")
    ax[1].legend(fontsize=8)
    ax[2].plot(s, [r["median_spacing_frac"] for r in rows], "o-")
    ax[2].axhline(1 / 3, color="k", ls="--", lw=0.8)
    ax[2].set(xlabel="optimiser step", ylabel="median spacing / side", ylim=(0, 1))
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a slgcm-train run directory with snapshots/")
    ap.add_argument("--gridstats", default=str(Path(sys.executable).parent / "gridstats"))
    args = ap.parse_args()
    rows = curve(args.run, args.gridstats)
    out = args.run / "gridness_curve.csv"
    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, out)
    with np.load(args.run / "snapshots" / "step_00000000.npz") as z:
        cfg = json.loads(str(z["config"]))
    plot(rows, args.run / "gridness_curve.png", f"{args.run.name}: seed {cfg.get('seed')}")
    print(f"wrote {out} and {args.run / 'gridness_curve.png'}")


if __name__ == "__main__":
    main()
