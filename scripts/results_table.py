#!/usr/bin/env python
"""Print the headline numbers of finished experiment runs as one Markdown table (the tables of docs/results.md).

    python scripts/results_table.py [--search K] RUN_DIR [RUN_DIR ...]

Each RUN_DIR is one ``scripts/experiment.sh`` run: the table reads ``report/summary.json`` (gridstats' headline),
``eval/decoding_error.csv`` (slgcm-eval) and the step count of ``checkpoints/last.ckpt``. A run that has not got
as far as its report is listed with the reason instead of numbers.

``--search K`` (scripts/search.sh): the runs are jobs of a Hydra multirun, each also scored on its K-step windows
(``report-wK/``); rows are sorted by the search's objective, the units in gridstats' strict grid class (above all
three nulls, six clean peaks) on those windows, and four columns follow: that objective (with the units above the
null in brackets), the six-fold share of the autocorrelogram ring on the windows (median over the units above the
null, and the number of those with a share > 0.5), the training wall time from Lightning's timer in the
checkpoint, and the job's overrides from ``.hydra/overrides.yaml``.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

COLUMNS = (
    "run", "steps", "top 60°", "above null (of the units)", "median spacing m (of side)", "classified grid",
    "border above null", "HD above null", "decoding median cm", "decoding error at t=0 / 50 / 99 cm",
)  # fmt: skip


def _steps(run: Path) -> str:
    import torch  # only here: the rest of the table needs no torch

    ckpt = torch.load(run / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=False)
    return f"{int(ckpt['global_step']):,}"


def _error_by_step(run: Path) -> str:
    with open(run / "eval" / "decoding_error.csv", newline="") as f:
        rows = {int(r["step"]): float(r["pos_err_cm"]) for r in csv.DictReader(f)}
    last = max(rows)
    return " / ".join(f"{rows[s]:.0f}" for s in (0, min(50, last), last))


def _spacing(s: dict) -> str:
    m = s["median_spacing_above_null_m"]
    if m is None or m != m:  # no unit above the null: no spacing to report
        return "—"
    return f"{m:.2f} ({s['median_spacing_above_null_frac']:.2f})"


def row(run: Path) -> list[str]:
    """One table row for a run directory."""
    summary = run / "report" / "summary.json"
    if not summary.is_file():
        return [run.name, "not finished: no report/summary.json"] + [""] * (len(COLUMNS) - 2)
    s = json.loads(summary.read_text())
    return [
        run.name,
        _steps(run),
        f"{s['top_score_60']:.2f}",
        f"{s['n_above_null_grid']} ({100 * s['frac_above_null_grid']:.1f}%)",
        _spacing(s),
        str(s["n_grid"]),
        str(s["n_above_null_border"]),
        str(s["n_above_null_hd"]),
        f"{s['median_decoding_error_cm']:.1f}",
        _error_by_step(run),
    ]


SEARCH_COLUMNS = ("strict grid on {k}-step windows (above null)", "six-fold share on windows (median above null; n > 0.5)",
                  "training wall min", "overrides")


def _hexagonality(report: Path) -> str:
    import numpy as np
    import pyarrow.parquet as pq

    t = pq.read_table(report / "scores.parquet", columns=["score_60", "grid_threshold", "hex_share"])
    s60, bar, share = (np.asarray(t[c], dtype=np.float64) for c in ("score_60", "grid_threshold", "hex_share"))
    above = share[s60 >= bar]
    above = above[np.isfinite(above)]
    return f"{np.median(above):.2f}; {int((above > 0.5).sum())}" if above.size else "—"


def _wall_min(run: Path) -> str:
    import torch

    ckpt = torch.load(run / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=False)
    timer = (ckpt.get("callbacks") or {}).get("Timer")  # Lightning's, present when trainer.max_time was set
    return f"{sum(timer['time_elapsed'].values()) / 60:.1f}" if timer else "—"


def _overrides(run: Path) -> str:
    path = run / ".hydra" / "overrides.yaml"
    if not path.is_file():
        return "—"
    keep = [ln[2:].strip() for ln in path.read_text().splitlines() if ln.startswith("- ")]
    return "`" + " ".join(o for o in keep if not o.startswith(("data.root=", "hydra."))) + "`"


def search_row(run: Path, window: int) -> tuple[int, list[str]]:
    """A row of the search table and its objective: the strict grid units on ``window``-step windows (the
    ``report-wK/`` of ``WINDOW_STEPS=K scripts/experiment.sh``), -1 for a run without that report."""
    base = row(run)
    report = run / f"report-w{window}"
    if not (report / "summary.json").is_file():
        return -1, base + ["not scored on windows", "", "", _overrides(run)]
    s = json.loads((report / "summary.json").read_text())
    objective = int(s["n_grid"])
    return objective, base + [f"**{objective}** ({s['n_above_null_grid']})", _hexagonality(report), _wall_min(run),
                              _overrides(run)]


def main(argv: list[str]) -> int:
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__.strip())
        return 2
    search = argv[0] == "--search"
    window = 0
    if search:
        if len(argv) < 2 or not argv[1].isdigit() or int(argv[1]) < 1:
            print(f"results_table: error: expected --search K (the window, in steps, of the objective), got "
                  f"{' '.join(argv[:2])}", file=sys.stderr)
            return 2
        window, argv = int(argv[1]), argv[2:]
    missing = [a for a in argv if not Path(a).is_dir()]
    if missing:
        print(f"results_table: error: expected run directories, got {', '.join(missing)}", file=sys.stderr)
        return 2
    columns = COLUMNS + tuple(c.format(k=window) for c in SEARCH_COLUMNS) if search else COLUMNS
    print("| " + " | ".join(columns) + " |")
    print("|" + "---|" * len(columns))
    if search:
        rows = sorted((search_row(Path(a), window) for a in argv), key=lambda r: -r[0])  # stable: ties keep their order
        for _, cells in rows:
            print("| " + " | ".join(cells) + " |")
        return 0
    for a in argv:
        print("| " + " | ".join(row(Path(a))) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
