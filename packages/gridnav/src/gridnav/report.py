"""What a homing run leaves beside its table: ``summary.md``, ``summary.json`` and the figures."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from gridnav.arena import Arena
from gridnav.run import Condition
from gridnav.stepfile import load_step_function
from gridnav.summary import markdown, summarise

__all__ = ["write_report"]


def _save(fig, path: Path) -> None:
    import matplotlib.pyplot as plt

    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    fig.savefig(tmp, dpi=130)
    plt.close(fig)
    tmp.replace(path)


def write_report(out: str | Path, *, seed: int = 0) -> list[dict]:
    """Summarise ``out/homing.parquet`` into ``summary.md``/``summary.json`` and draw the figures; return the rows."""
    import pyarrow.parquet as pq

    from gridnav.plots import error_vs_outbound, example_paths, probes_figure

    out = Path(out)
    table = pq.read_table(out / "homing.parquet")
    rows = summarise(table.to_pydict(), seed=seed)
    (out / "summary.md").write_text(markdown(rows))
    (out / "summary.json").write_text(json.dumps(rows, indent=1))
    _save(error_vs_outbound(rows), out / "error_vs_outbound.png")
    fig = probes_figure(rows)
    if fig is not None:
        _save(fig, out / "probes.png")
    meta = json.loads(table.schema.metadata[b"gridnav"])
    first = sorted(meta["networks"])[0]
    cfg = meta["config"]
    outbound = 20.0 if 20.0 in cfg["outbound_m"] else cfg["outbound_m"][len(cfg["outbound_m"]) // 2]
    noise = 1.0 if 1.0 in cfg["noise_scales"] else cfg["noise_scales"][0]
    key = Condition(first, noise, outbound, "none").key
    paths_file = out / "paths" / f"{key}.npz"
    if paths_file.is_file():
        _, step_meta = load_step_function(meta["networks"][first]["step"])
        with np.load(paths_file) as f:
            paths = {k: f[k] for k in f.files}
        arena = Arena.from_geometry(step_meta.geometry, step_meta.extent)
        _save(example_paths(paths, arena, title=f"{first}: {outbound:g} m outbound, noise {noise:g}× default"),
              out / "paths.png")
    return rows
