"""Figures of the best units of each class, and a self-contained HTML report."""

from __future__ import annotations

import base64
import dataclasses
import html
import json
import os
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._atomic import write_bytes
from ._validation import GridstatsWarning
from .autocorr import autocorrelograms
from .headdirection import hd_scores
from .plots import polar_grid, ratemap_grid, sac_grid, save_figure, share_histogram, spacing_histogram
from .ratemaps import ratemaps
from .settings import ScoreSettings
from .table import METADATA_KEY

if TYPE_CHECKING:
    import pyarrow as pa

__all__ = ["make_figures", "write_report"]

_COLUMNS = ("unit", "class", "score_60", "hex_share", "score_90", "spacing", "orientation", "n_peaks", "n_fields", "coherence",
            "border", "mvl", "preferred_direction", "spatial_info")  # fmt: skip


def _top(values: ArrayLike, k: int, members: ArrayLike | None = None) -> NDArray[np.intp]:
    """Indices of the k best finite values, units of the class (``members``) first."""
    v = np.asarray(values, dtype=np.float64)
    key = np.where(np.isnan(v), np.inf, -v)  # NaN last
    if members is not None:
        key = key + np.where(members, 0.0, 1e12)
    order = np.argsort(key, kind="stable")
    return order[: min(k, int(np.isfinite(v).sum()))]


def make_figures(
    data: Mapping[str, Any],
    table: pa.Table,
    *,
    top: int = 16,
    out_dir: str | os.PathLike[str],
    settings: ScoreSettings | None = None,
    bins: int | tuple[int, int] = 32,
    sigma: float = 0.0,
    hd_bins: int = 36,
    nan_mode: str = "exclude",
) -> dict[str, list[Path]]:
    """Write the figures for a scored activations file.

    Parameters
    ----------
    data : dict
        From :func:`gridstats.io.read_activations` (``extent`` filled in).
    table : pyarrow.Table
        From :func:`gridstats.score` on the same data.
    top : int, keyword-only
        Units per figure. Default 16.
    out_dir : path, keyword-only
        Existing directory; figures are ``<name>.png`` and ``<name>.pdf``.
    settings : ScoreSettings, optional, keyword-only
        As used for the table (its extent is ``data["extent"]``; ``nan_mode``: how the SAC figure treats
        unvisited bins; with a ``geometry``, the rate maps are NaN outside its free area and show its outline),
        instead of the four keywords below.
    bins, sigma, hd_bins, nan_mode : keyword-only
        As used for the table.

    Returns
    -------
    figures : dict
        Figure name -> list of written paths: ``grid_ratemaps`` and ``grid_sacs`` (top units by 60-degree
        gridness, the paper's Figures 10 and 11), ``border_ratemaps`` (top by border score) and
        ``hd_polar`` (top by resultant length, when headings are present), ``spacing_histogram`` (all
        units, and those above their gridness null) and ``hex_share_histogram`` (the six-fold share
        ``hex_share`` of the same two groups). Units of the figure's class
        come first, best first; the rest of the panels go to the best of the other units. Empty when no
        unit has a finite score to rank by (all-NaN or constant input).
    """
    with warnings.catch_warnings():
        # The maps are rebuilt from data that scoring has already warned about: say it once, not twice.
        warnings.simplefilter("ignore", GridstatsWarning)
        s = ScoreSettings.from_keywords(settings, bins=bins, sigma=sigma, hd_bins=hd_bins, nan_mode=nan_mode)
        return _make_figures(data, table, top, Path(out_dir), dataclasses.replace(s, extent=data["extent"]))


def _make_figures(data: Mapping[str, Any], table: pa.Table, top: int, out_dir: Path,
                  s: ScoreSettings) -> dict[str, list[Path]]:  # fmt: skip
    ext = s.extent_of(data["positions"])
    # The arena's outline on every rate map (not on the autocorrelograms: their axes are shifts, not places).
    outline = () if s.geometry is None else (s.geometry.boundary_m, *s.geometry.holes_m)
    col = {k: np.asarray(table[k]) for k in table.column_names if k != "class"}
    cls = table["class"].to_pylist()
    out = {}
    idx = _top(col["score_60"], top, col["is_grid"])
    if idx.size:
        maps = ratemaps(data["positions"], data["activations"][:, idx], settings=s)
        titles = [f"u{u} {cls[u]}\ng60 {col['score_60'][u]:.2f} g90 {col['score_90'][u]:.2f} sp {_m(col['spacing'][u])}"
                  for u in idx]  # fmt: skip
        fig = ratemap_grid(maps, titles, extent=ext, outline=outline,
                           suptitle="Rate maps, top units by 60° gridness (classified grid first)")
        out["grid_ratemaps"] = save_figure(fig, out_dir / "grid_ratemaps")
        fig = sac_grid(autocorrelograms(maps, nan_mode=s.nan_mode), titles, suptitle="Autocorrelograms, top units by 60° gridness (classified grid first)")
        out["grid_sacs"] = save_figure(fig, out_dir / "grid_sacs")
    idx = _top(col["border"], top, col["is_border"])
    if idx.size:
        maps = ratemaps(data["positions"], data["activations"][:, idx], settings=s)
        titles = [f"u{u} {cls[u]}\nb {col['border'][u]:.2f} cM {col['border_cm'][u]:.2f}" for u in idx]
        fig = ratemap_grid(maps, titles, extent=ext, outline=outline,
                           suptitle="Rate maps, top units by border score (classified border first)")
        out["border_ratemaps"] = save_figure(fig, out_dir / "border_ratemaps")
    if data.get("headings") is not None:
        idx = _top(col["mvl"], top, col["is_hd"])
        if idx.size:
            h = hd_scores(data["headings"], data["activations"][:, idx], bins=s.hd_bins, rayleigh=False)
            titles = [f"u{u} {cls[u]}\nR {col['mvl'][u]:.2f} at {round(col['preferred_direction'][u]) % 360}°" for u in idx]
            fig = polar_grid(h["tuning"], h["bin_centres"], titles, suptitle="Head-direction tuning, top units")
            out["hd_polar"] = save_figure(fig, out_dir / "hd_polar")
    if np.isfinite(col["spacing"]).any():
        with np.errstate(invalid="ignore"):
            above = col["score_60"] >= col["grid_threshold"]
        side = float(min(ext[0][1] - ext[0][0], ext[1][1] - ext[1][0]))
        fig = spacing_histogram(col["spacing"], col["spacing"][above], side_m=side)
        out["spacing_histogram"] = save_figure(fig, out_dir / "spacing_histogram")
    if "hex_share" in col and np.isfinite(col["hex_share"]).any():
        with np.errstate(invalid="ignore"):
            above = col["score_60"] >= col["grid_threshold"]
        fig = share_histogram(col["hex_share"], col["hex_share"][above])
        out["hex_share_histogram"] = save_figure(fig, out_dir / "hex_share_histogram")
    return out


def _geometry_note(config: Mapping[str, Any]) -> str:
    """What the page says of the arena: nothing without a geometry (the page is then as it always was)."""
    g = config.get("geometry")
    if not isinstance(g, Mapping):
        return ""
    return (f"; arena geometry: {html.escape(str(g.get('shape')))}, {len(g.get('holes_m', []))} holes, "
            f"{len(g.get('walls_m', []))} walls (bins outside the free area are blank; border scores against its walls)")


def _brief(x: Any) -> Any:
    """The metadata for the page, each geometry's polygons replaced by their vertex counts (they would fill it)."""
    if isinstance(x, dict):
        return {k: _brief_geometry(v) if k == "geometry" and isinstance(v, dict) else _brief(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_brief(v) for v in x]
    return x


def _brief_geometry(g: dict[str, Any]) -> dict[str, Any]:
    def count(v: Any) -> Any:
        return f"<{len(v)} points>" if v and isinstance(v[0], list) and not isinstance(v[0][0], list) else [count(p) for p in v]

    return {k: count(v) if k in ("boundary_m", "holes_m", "walls_m") and isinstance(v, list) else v for k, v in g.items()}


def _m(v: float) -> str:
    return "–" if not np.isfinite(v) else f"{v:.2f} m"


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return "" if np.isnan(v) else f"{v:.3f}"
    return html.escape(str(v))


def _img(path: str | os.PathLike[str], title: str, link: str = "") -> str:
    b64 = base64.b64encode(Path(path).read_bytes()).decode()
    return f"<h2>{html.escape(title)}{link}</h2><img src='data:image/png;base64,{b64}'>"


def write_report(data: Mapping[str, Any], table: pa.Table, figures: Mapping[str, Sequence[Path]],
                 out_dir: str | os.PathLike[str], *, summary: Mapping[str, Any] | None = None,
                 extra_figures: Sequence[str | os.PathLike[str]] = ()) -> Path:  # fmt: skip
    """Write ``report.html`` into ``out_dir``: headline, class counts, every figure (embedded), the table.

    Parameters
    ----------
    data, table, figures
        As for :func:`make_figures` and its result.
    out_dir : path
        Existing directory.
    summary : dict, optional, keyword-only
        From :func:`gridstats.summary.headline`; shown first, and also written as ``summary.json`` and
        ``headline.txt`` beside the report.
    extra_figures : sequence of paths to PNG files, keyword-only
        Figures made elsewhere (training curves, decoding error), embedded under their file names.

    Returns
    -------
    path : Path

    Raises
    ------
    GridstatsOutputError
        A write failed (a full disk, an unwritable folder). Each file is written atomically, so every file
        in ``out_dir`` is then either the earlier one or a complete new one.
    """
    from .summary import format_headline

    meta = json.loads(table.schema.metadata[METADATA_KEY])
    classes = table["class"].to_pylist()
    counts = {c: classes.count(c) for c in ("grid", "border", "head-direction", "none")}
    head = []
    if summary is not None:
        text = format_headline(summary)
        write_bytes((json.dumps(summary, indent=1) + "\n").encode(), Path(out_dir) / "summary.json")
        write_bytes((text + "\n").encode(), Path(out_dir) / "headline.txt")
        head = ["<h2>Headline</h2><ul>" + "".join(f"<li>{html.escape(x)}</li>" for x in text.splitlines()) + "</ul>"]
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'><title>gridstats report</title>",
        "<style>body{font-family:sans-serif;margin:2em;max-width:1200px}table{border-collapse:collapse;"
        "font-size:12px}td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}img{max-width:100%}"
        "pre{background:#f4f4f4;padding:1em;font-size:11px}</style></head><body>",
        f"<h1>gridstats report: {html.escape(Path(data['path']).name)}</h1>",
        f"<p>{meta['config']['n_units']} units, {meta['config']['n_samples']} samples, "
        f"{meta['config']['bins'][0]}×{meta['config']['bins'][1]} bins over extent {meta['config']['extent']} m"
        + _geometry_note(meta["config"]) + ".</p>",
        *head,
        "<h2>Classes</h2><ul>" + "".join(f"<li>{k}: {v}</li>" for k, v in counts.items()) + "</ul>",
    ]
    for name, paths in figures.items():
        png = next(p for p in paths if str(p).endswith(".png"))
        pdf = next((p for p in paths if str(p).endswith(".pdf")), None)
        parts.append(_img(png, name.replace("_", " "), f" (<a href='{Path(pdf).name}'>PDF</a>)" if pdf else ""))
    for path in extra_figures:
        parts.append(_img(path, Path(path).stem.replace("_", " ")))
    cols = [c for c in _COLUMNS if c in table.column_names]
    rows = table.select(cols).to_pylist()
    parts.append("<h2>Scores</h2><table><tr>" + "".join(f"<th>{c}</th>" for c in cols) + "</tr>")
    parts.extend("<tr>" + "".join(f"<td>{_fmt(r[c])}</td>" for c in cols) + "</tr>" for r in rows)
    parts.append("</table><h2>Configuration and versions</h2>")
    parts.append(f"<pre>{html.escape(json.dumps(_brief(meta), indent=1)[:20000])}</pre></body></html>")
    return write_bytes("\n".join(parts).encode(), Path(out_dir) / "report.html")
