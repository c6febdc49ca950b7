"""Headline numbers of a scored population: how many units beat their null, at what spacing, and how well the
network decodes position.

A unit counts as *above the null* for a score when the score reaches the unit's bar in the table
(``grid_threshold``, ``border_threshold``, ``hd_threshold``): the larger of the fixed threshold, the 95th
percentile of the null file (e.g. the untrained network) and the unit's own shuffle percentile. That is a weaker
test than the class (``grid`` also needs a clean six-peak autocorrelogram at a spacing below 0.45 of the arena),
so both are reported: box-scale three-lobed patterns beat the null on gridness without being grids.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    import pyarrow as pa

__all__ = ["headline", "format_headline"]


def _finite_median(v: ArrayLike) -> float:
    a = np.asarray(v, dtype=np.float64)
    a = a[np.isfinite(a)]
    return float(np.median(a)) if a.size else float("nan")


def headline(table: pa.Table, *, side_m: float, decoded_positions: ArrayLike | None = None,
             positions: ArrayLike | None = None) -> dict[str, Any]:  # fmt: skip
    """Summary numbers of a score table.

    Parameters
    ----------
    table : pyarrow.Table
        From :func:`gridstats.score`.
    side_m : float, metres, keyword-only
        Arena side (the shorter one for a rectangle), to express spacings as a fraction of it.
    decoded_positions, positions : (n_samples, 2) float arrays, metres, optional, keyword-only
        The network's decoded and the true positions; when both are given the decoding error is reported.

    Returns
    -------
    summary : dict
        ``n_units``; ``top_score_60`` (max over units); ``n_above_null_grid`` and ``frac_above_null_grid``
        (units whose 60° gridness reaches their bar); ``spacing_above_null_m`` (list of those units'
        spacings, metres) with its median ``median_spacing_above_null_m`` and
        ``median_spacing_above_null_frac`` (of ``side_m``); ``n_grid``, ``n_border``, ``n_hd`` (classes);
        ``n_above_null_border``, ``n_above_null_hd``; ``null_file`` (the null files joined by " and "),
        ``null_files`` (their list) and ``n_shuffles`` (the nulls behind the bars); and, with
        positions, ``median_decoding_error_cm`` and ``mean_decoding_error_cm``; with an arena geometry (the
        table's ``config.geometry_shape``), ``geometry_shape`` (absent without one).
    """
    col = {k: np.asarray(table[k]) for k in table.column_names if k != "class"}
    classes = table["class"].to_pylist()
    s60, spacing = col["score_60"].astype(np.float64), col["spacing"].astype(np.float64)
    with np.errstate(invalid="ignore"):
        above = s60 >= col["grid_threshold"]
        above_b = col["border"].astype(np.float64) >= col["border_threshold"]
        above_hd = col["mvl"].astype(np.float64) >= col["hd_threshold"]
    meta = json.loads(table.schema.metadata[b"gridstats"]) if table.schema.metadata else {}
    out = {
        "n_units": int(s60.size),
        "top_score_60": float(np.nanmax(s60)) if np.isfinite(s60).any() else float("nan"),
        "n_above_null_grid": int(above.sum()),
        "frac_above_null_grid": float(above.mean()) if s60.size else float("nan"),
        "spacing_above_null_m": [float(x) for x in spacing[above]],
        "median_spacing_above_null_m": _finite_median(spacing[above]),
        "side_m": float(side_m),
        "n_grid": classes.count("grid"),
        "n_border": classes.count("border"),
        "n_hd": classes.count("head-direction"),
        "n_above_null_border": int(above_b.sum()),
        "n_above_null_hd": int(above_hd.sum()),
        "null_file": (meta.get("source") or {}).get("null_file"),
        "null_files": (meta.get("source") or {}).get("null_files") or [],
        "n_shuffles": int((meta.get("shuffle") or {}).get("n_shuffles") or 0),
    }
    out["median_spacing_above_null_frac"] = out["median_spacing_above_null_m"] / float(side_m)
    shape = (meta.get("config") or {}).get("geometry_shape")
    if shape is not None:  # only then: a summary without a geometry holds what it always did
        out["geometry_shape"] = shape
    if decoded_positions is not None and positions is not None:
        err = np.linalg.norm(np.asarray(decoded_positions, np.float64) - np.asarray(positions, np.float64), axis=-1)
        err = err[np.isfinite(err)] * 100.0
        out["median_decoding_error_cm"] = float(np.median(err)) if err.size else float("nan")
        out["mean_decoding_error_cm"] = float(err.mean()) if err.size else float("nan")
    return out


def format_headline(s: Mapping[str, Any]) -> str:
    """The summary as a few plain-text lines (what ``gridstats report`` prints and writes to headline.txt)."""
    pct = 100.0 * s["frac_above_null_grid"]
    lines = [
        f"top 60° gridness: {s['top_score_60']:.2f}",
        f"units above the null threshold (60° gridness): {s['n_above_null_grid']} of {s['n_units']} ({pct:.1f}%)",
        f"median grid spacing of those units: {s['median_spacing_above_null_m']:.2f} m "
        f"({s['median_spacing_above_null_frac']:.2f} of the {s['side_m']:g} m side)",
        f"classified: {s['n_grid']} grid, {s['n_border']} border, {s['n_hd']} head-direction "
        f"(above null: {s['n_above_null_border']} on border score, {s['n_above_null_hd']} on head direction)",
    ]
    nulls = [f"{s['n_shuffles']} shuffles"] if s["n_shuffles"] else []
    files = s.get("null_files") or ([s["null_file"]] if s["null_file"] else [])
    nulls += [f"null file {f}" for f in files]
    # each null has its own percentile and a unit must beat them all: the bar is the largest, not a pooled one
    lines.append("null threshold: 95th percentile of " + (" and of ".join(nulls) if nulls else "no null (fixed bar only)"))
    if s.get("geometry_shape") is not None:
        lines.append(f"arena geometry: {s['geometry_shape']} (maps NaN outside its free area, border scores "
                     "against its walls)")
    if "median_decoding_error_cm" in s:
        lines.append(f"median position decoding error: {s['median_decoding_error_cm']:.1f} cm "
                     f"(mean {s['mean_decoding_error_cm']:.1f} cm)")
    return "\n".join(lines)
