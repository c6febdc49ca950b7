"""Gridness versus training steps for one slgcm run, from its activation snapshots.

Scores every ``RUN/snapshots/step_*.npz`` with the ``gridstats score`` command (slgcm itself never imports
gridstats) and prints, per snapshot: the maximum 60° gridness over the linear units, how many units exceed 0.5 and
0.8, the median grid spacing (m) of the units above 0.8 with that spacing as a fraction of the arena side, and
the decoding error logged at that step. Step 0 is the untrained network, i.e. the chance level.

Usage: ``python bench/slgcm_gridness_curve.py RUN_DIR``.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np


def score(snapshot: Path, out: Path) -> list[dict]:
    gridstats = Path(sys.executable).parent / "gridstats"
    subprocess.run([str(gridstats), "score", str(snapshot), "--out", str(out)], check=True, capture_output=True)
    with open(out) as f:
        return list(csv.DictReader(f))


def val_errors(run: Path) -> dict[int, float]:
    path = run / "csv" / "metrics.csv"
    if not path.is_file():
        return {}
    with open(path) as f:
        return {int(r["step"]): float(r["val/pos_err_cm"]) for r in csv.DictReader(f) if r.get("val/pos_err_cm")}


def main() -> None:
    if len(sys.argv) != 2:
        # `make bench` runs every script without arguments: this one needs a trained run, so it only explains.
        print("usage: python bench/slgcm_gridness_curve.py RUN_DIR (a slgcm-train run with snapshots/)")
        return
    run = Path(sys.argv[1])
    side = None
    errs = val_errors(run)
    print(f"{'step':>7} {'max60':>6} {'n>0.5':>6} {'n>0.8':>6} {'spacing>0.8 (m)':>16} {'/side':>6} "
          f"{'gridstats grid':>14} {'val err cm':>10}")
    with tempfile.TemporaryDirectory() as tmp:
        for snap in sorted((run / "snapshots").glob("step_*.npz")):
            step = int(snap.stem.split("_")[1])
            if side is None:
                with np.load(snap) as z:
                    ext = z["extent"]
                    side = float(ext[0, 1] - ext[0, 0])
                    cfg = json.loads(str(z["config"]))
            rows = score(snap, Path(tmp) / f"{step}.csv")
            s60 = np.array([float(r["score_60"]) for r in rows])
            sp = np.array([float(r["spacing"]) for r in rows])
            good = s60 > 0.8
            med = float(np.nanmedian(sp[good])) if good.any() else float("nan")
            n_grid = sum(r["class"] == "grid" for r in rows)
            err = min(errs.items(), key=lambda kv: abs(kv[0] - step))[1] if errs else float("nan")
            print(f"{step:>7} {np.nanmax(s60):6.2f} {int((s60 > 0.5).sum()):>6} {int(good.sum()):>6} "
                  f"{med:>16.2f} {med / side:>6.2f} {n_grid:>14} {err:>10.1f}")
    print(f"arena side {side} m; place cells sigma {cfg['cells']['place']['sigma_m']} m "
          f"(ref side {cfg['cells']['place']['sigma_ref_side_m']}), optim {cfg['optim']['_target_']} "
          f"lr {cfg['optim']['lr']}, batch {cfg['data']['batch_size']}, seed {cfg['seed']}")


if __name__ == "__main__":
    main()
