#!/usr/bin/env python
"""Print the arena comparison of scripts/arenas.sh as one Markdown table (docs/results.md, "Arenas").

    python scripts/arena_table.py RUN_DIR [RUN_DIR ...]

Each RUN_DIR is one ``scripts/experiment.sh`` run scored on its 20-step windows: the table reads
``report-w20/summary.json`` (the linear layer), ``report-w20-lstm/summary.json`` (the LSTM's hidden units, when
there), the dataset's ``manifest.json`` (arena, coverage; found through the export's recorded config) and the step
count of ``checkpoints/last.ckpt``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import h5py

COLUMNS = (
    "run", "arena", "coverage CV (free bins)", "steps", "strict grid (above null) of 256", "median spacing m (of side)",
    "border, linear", "border, LSTM (of 128)", "HD, LSTM", "decoding median cm",
)  # fmt: skip


def _arena(manifest: dict) -> str:
    a = manifest["config"]["env"]["arena"]
    shape = a.get("shape", "square")
    if shape == "circle":
        text = f"circle {a['side_m']:g} m"
    elif shape == "rectangle":
        text = f"rectangle {a['width_m']:g} x {a['height_m']:g} m"
    elif shape == "polygon":
        text = f"polygon of {len(a['vertices'])}"
    else:
        text = f"square {a['side_m']:g} m"
    if a.get("obstacles"):
        text += f", {len(a['obstacles'])} obstacles"
    return text


def row(run: Path) -> list[str]:
    import torch  # only here: the table's other columns need no torch

    s = json.loads((run / "report-w20" / "summary.json").read_text())
    lstm_path = run / "report-w20-lstm" / "summary.json"
    lstm = json.loads(lstm_path.read_text()) if lstm_path.exists() else None
    with h5py.File(run / "acts-w20.h5", "r") as f:
        config = json.loads(f["config"][()].decode())
    manifest = json.loads((Path(config["dataset"]["root"]) / "manifest.json").read_text())
    steps = int(torch.load(run / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=False)["global_step"])
    m = s["median_spacing_above_null_m"]
    spacing = "—" if m is None or m != m else f"{m:.2f} ({s['median_spacing_above_null_frac']:.2f})"
    return [
        run.name, _arena(manifest), f"{manifest['coverage']['cv']:.3f}", f"{steps:,}",
        f"{s['n_grid']} ({s['n_above_null_grid']})", spacing, str(s["n_border"]),
        "—" if lstm is None else f"{lstm['n_border']} ({lstm['n_above_null_border']})",
        "—" if lstm is None else str(lstm["n_hd"]), f"{s['median_decoding_error_cm']:.1f}",
    ]  # fmt: skip


def main(argv: list[str]) -> int:
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__.strip())
        return 0 if argv else 2
    print("| " + " | ".join(COLUMNS) + " |")
    print("|" + "---|" * len(COLUMNS))
    for arg in argv:
        run = Path(arg)
        try:
            print("| " + " | ".join(row(run)) + " |")
        except (OSError, KeyError, ValueError) as exc:
            print(f"| {run.name} | not finished: {exc} |" + " |" * (len(COLUMNS) - 2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
