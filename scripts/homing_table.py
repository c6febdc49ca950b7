"""Print the homing results of ``gridnav home`` runs as the Markdown tables of docs/results.md ("Homing").

    .venv/bin/python scripts/homing_table.py OUT_DIR [OUT_DIR ...]

For each run folder (its ``summary.json``): per noise scale, one row per outbound length, each estimator's share of
trials ending within 1 m of home with its Wilson 95 % interval and the mean final distance; then the probes.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ORDER = ("oracle", "odometry", "place", "readout", "untrained")


def cell(r: dict) -> str:
    return (f"{100 * r['success_1m']:.0f} % [{100 * r['success_1m_lo']:.0f}, {100 * r['success_1m_hi']:.0f}]; "
            f"{r['final_m']:.2f} m")


def main(folders: list[str]) -> None:
    for folder in folders:
        rows = json.loads((Path(folder) / "summary.json").read_text())
        nets = sorted({n for r in rows for n in r["success_1m_by_network"]})
        print(f"### {Path(folder).name} ({len(nets)} networks: {', '.join(nets)}; n = trials x networks)\n")
        for noise in sorted({r["noise_scale"] for r in rows if r["probe"] == "none"}):
            sel = [r for r in rows if r["probe"] == "none" and r["noise_scale"] == noise]
            ests = [e for e in ORDER if any(r["estimator"] == e for r in sel)]
            print(f"Noise {noise:g}x default: within 1 m [95 % CI]; mean final distance\n")
            print("| outbound | n | " + " | ".join(ests) + " |")
            print("|---" * (len(ests) + 2) + "|")
            for out in sorted({r["outbound_m"] for r in sel}):
                by = {r["estimator"]: r for r in sel if r["outbound_m"] == out}
                n = next(iter(by.values()))["n"]
                print(f"| {out:g} m | {n} | " + " | ".join(cell(by[e]) if e in by else "" for e in ests) + " |")
            print()
        probes = [r for r in rows if r["probe"] != "none"]
        if probes:
            print("Probes: within 1 m of the goal used [95 % CI]; mean final distance (fake goal: and within 1 m of "
                  "home)\n")
            print("| probe | estimator | n | result | angle error at the start (median) |")
            print("|---|---|---|---|---|")
            for r in probes:
                extra = f"; home {100 * r['home_1m']:.0f} %" if r["probe"] == "fake_goal" else ""
                print(f"| {r['probe']} | {r['estimator']} | {r['n']} | {cell(r)}{extra} | {r['angle_error_deg']:.0f}° |")
            print()


if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] in ("-h", "--help"):
        print(__doc__)
        raise SystemExit(2)
    main(sys.argv[1:])
