"""``score``: every score of every unit in one table, with a documented classification."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from importlib import metadata
from typing import Any

import numpy as np
import pyarrow as pa
from numpy.typing import ArrayLike, NDArray

from ._binning import bin_index, split_samples
from ._validation import FloatArray, GridstatsInputError, warn
from .fields import border_scores, field_labels, spatial_coherence
from .geometry import Geometry, free_mask, wall_distances
from .gridness import grid_scores
from .headdirection import hd_from_sums, hd_index
from .information import spatial_information
from .ratemaps import accumulate, maps_from_sums
from .settings import ScoreSettings
from .shuffle import NullThresholds

__all__ = ["Thresholds", "score", "classify", "METADATA_KEY"]

METADATA_KEY = b"gridstats"
CLASSES = ("grid", "border", "head-direction", "none")


@dataclasses.dataclass(frozen=True)
class Thresholds:
    """Fixed classification thresholds (a unit must also beat any null thresholds given to :func:`score`).

    Attributes
    ----------
    grid_score : float
        Least 60-degree gridness of a grid unit. Default 0.37.
    grid_coherence : float
        Least spatial coherence of a grid unit: rejects pixel noise, whose sparse-sampling SACs can score
        above 1. Default 0.5.
    grid_min_peaks : int
        Least number of the six nearest SAC peaks at a common distance (``n_peaks``). Default 5.
    grid_max_peak_gap : float, degrees
        Largest departure from 60 degrees of the angle between successive peaks of the six (``peak_gap``).
        Default 15.
    grid_min_peak_sac : float
        Least SAC value at each of the six peaks (``peak_min``). Default 0.2.
    grid_max_spacing : float, fraction of the map side
        Largest grid spacing (``spacing_bins / n``): peaks farther out sit where the SAC overlaps are small
        and noisy. Default 0.45.
    border_score : float
        Least border score of a border unit. Default 0.5 (Solstad et al. 2008).
    border_coherence : float
        Least spatial coherence of a border unit. Default 0.5.
    hd_mvl : float
        Least mean resultant length of a head-direction unit. Default 0.47.
    hd_rayleigh_p : float
        Largest Rayleigh p-value of a head-direction unit. Default 0.001.
    null_percentile : int
        Which percentile of a null (shuffles or a null file) a score must exceed. Default 95.
    """

    grid_score: float = 0.37
    grid_coherence: float = 0.5
    grid_min_peaks: int = 5
    grid_max_peak_gap: float = 15.0
    grid_min_peak_sac: float = 0.2
    grid_max_spacing: float = 0.45
    border_score: float = 0.5
    border_coherence: float = 0.5
    hd_mvl: float = 0.47
    hd_rayleigh_p: float = 0.001
    null_percentile: int = 95


def _null_bar(name: str, fixed: float, null: NullThresholds | None, shuffle: Mapping[str, Any] | None,
              percentile: int, U: int) -> FloatArray:  # fmt: skip
    bar = np.full(U, float(fixed))
    for source in (null, shuffle and shuffle.get("per_unit")):
        if source and name in source:
            if percentile not in source[name]:
                raise GridstatsInputError(
                    f"expected the null thresholds to hold percentile {percentile} for {name}, "
                    f"got {sorted(source[name])}; recompute them with that percentile"
                )
            bar = np.fmax(bar, np.broadcast_to(np.asarray(source[name][percentile], dtype=np.float64), (U,)))
    return bar


def classify(scores: Mapping[str, ArrayLike], *, n_side: int, thresholds: Thresholds | None = None,
             null: NullThresholds | None = None, shuffle: Mapping[str, Any] | None = None) -> dict[str, NDArray[Any]]:  # fmt: skip
    """Class of each unit: "grid", "border", "head-direction" or "none" (first match in that order).

    Parameters
    ----------
    scores : mapping of (U,) arrays
        Columns as produced by :func:`score`.
    n_side : int, bins, keyword-only
        Side of the rate maps (for ``grid_max_spacing``).
    thresholds : Thresholds, optional, keyword-only
    null : dict, optional, keyword-only
        Population thresholds from :func:`gridstats.null_thresholds`.
    shuffle : dict, optional, keyword-only
        Output of :func:`gridstats.shuffle_thresholds` (its per-unit thresholds are used).

    Returns
    -------
    classes : dict of (U,) arrays
        ``class`` (str), ``is_grid``, ``is_border``, ``is_hd`` (bool) and the bars used
        (``grid_threshold``, ``border_threshold``, ``hd_threshold``).
    """
    t = Thresholds() if thresholds is None else thresholds
    s60 = np.asarray(scores["score_60"], dtype=np.float64)
    U = s60.size
    p = int(t.null_percentile)
    gbar = _null_bar("score_60", t.grid_score, null, shuffle, p, U)
    bbar = _null_bar("border", t.border_score, null, shuffle, p, U)
    hbar = _null_bar("mvl", t.hd_mvl, null, shuffle, p, U)
    coh = np.asarray(scores["coherence"], dtype=np.float64)
    with np.errstate(invalid="ignore"):
        is_grid = (
            (s60 >= gbar)
            & (coh >= t.grid_coherence)
            & (np.asarray(scores["n_peaks"]) >= t.grid_min_peaks)
            & (np.asarray(scores["peak_gap"]) <= t.grid_max_peak_gap)
            & (np.asarray(scores["peak_min"]) >= t.grid_min_peak_sac)
            & (np.asarray(scores["spacing_bins"]) <= t.grid_max_spacing * n_side)
        )
        is_border = (np.asarray(scores["border"], dtype=np.float64) >= bbar) & (coh >= t.border_coherence)
        mvl = np.asarray(scores["mvl"], dtype=np.float64)
        is_hd = mvl >= hbar
        if "rayleigh_p" in scores:
            is_hd &= np.asarray(scores["rayleigh_p"], dtype=np.float64) <= t.hd_rayleigh_p
    cls = np.where(is_grid, "grid", np.where(is_border, "border", np.where(is_hd, "head-direction", "none")))
    return {"class": cls, "is_grid": is_grid, "is_border": is_border, "is_hd": is_hd,
            "grid_threshold": gbar, "border_threshold": bbar, "hd_threshold": hbar}  # fmt: skip


def _check_shuffle_settings(shuffle: Mapping[str, Any], own: ScoreSettings) -> None:
    """Refuse shuffle thresholds whose null maps were built differently from the maps being scored."""
    theirs = shuffle.get("settings")
    if theirs is None:
        raise GridstatsInputError("expected shuffle thresholds from gridstats.shuffle_thresholds (with their "
                                  "'settings'), got a dict without them")  # fmt: skip
    diff = own.differences(theirs)
    if diff:
        raise GridstatsInputError("expected shuffle thresholds computed with the settings of the scores, got "
                                  + "; ".join(diff) + "; pass the same options to shuffle_thresholds")


def _versions() -> dict[str, str]:
    out = {}
    for pkg in ("gridstats", "numpy", "scipy", "pyarrow"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "unknown"
    return out


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, float) and not np.isfinite(x):
        return None
    return x


def score(
    positions: ArrayLike,
    headings: ArrayLike | None,
    activations: ArrayLike,
    *,
    settings: ScoreSettings | None = None,
    bins: int | tuple[int, int] = 32,
    extent: ArrayLike | None = None,
    sigma: float = 0.0,
    min_occupancy: int = 1,
    hd_bins: int = 36,
    nan_mode: str = "exclude",
    min_max: bool = False,
    geometry: Geometry | None = None,
    thresholds: Thresholds | None = None,
    null: NullThresholds | None = None,
    shuffle: Mapping[str, Any] | None = None,
    source: Mapping[str, Any] | None = None,
) -> pa.Table:
    """Every score of every unit, and a classification, as one table.

    Parameters
    ----------
    positions : (..., 2) float array, metres
    headings : (...) float array, radians, or None
        Without headings the head-direction columns are NaN.
    activations : (..., U) float array
        Leading shape ``(T,)`` or ``(N, steps)``, as ``positions``.
    settings : ScoreSettings, optional, keyword-only
        Every rate-map, head-direction and gridness option in one object (:class:`gridstats.ScoreSettings`),
        instead of the eight keywords below (which build one; giving both is an error).
    bins, extent, sigma, min_occupancy : keyword-only
        Rate-map binning, smoothing and least samples per visited bin (see :func:`gridstats.ratemaps`);
        the extent defaults to the positions' min and max. Non-square maps (``bins=(ny, nx)``, ny != nx) get NaN
        gridness, spacing and orientation (one warning); square bin counts over a rectangular extent
        warn that gridness is distorted (see :func:`gridstats.grid_scores`).
    hd_bins : int, keyword-only
        Direction bins (see :func:`gridstats.hd_scores`). Default 36.
    nan_mode, min_max : keyword-only
        Gridness options (see :func:`gridstats.grid_scores`).
    geometry : Geometry, optional, keyword-only
        The arena (:mod:`gridstats.geometry`): bins outside its free area are NaN in every map, the border
        scores are measured against its walls (:func:`gridstats.border_scores` with ``wall_distance``), and the
        extent defaults to its ``extent_m``. Recorded in the metadata (``config.geometry`` and
        ``config.geometry_shape``).
    thresholds : Thresholds, optional, keyword-only
        Classification thresholds; default ``Thresholds()``.
    null, shuffle : dict, optional, keyword-only
        Null thresholds (:func:`gridstats.null_thresholds`, :func:`gridstats.shuffle_thresholds`) that the
        scores must also exceed. Shuffles must have been computed with the same bins, extent, sigma,
        min_occupancy, hd_bins, nan_mode and min_max (checked; a mismatch is an error).
    source : dict, optional, keyword-only
        Anything to record about the input (file name, its config), stored in the metadata.

    Returns
    -------
    table : pyarrow.Table
        One row per unit: ``unit``, ``score_60``, ``score_90``, ``mask_60``, ``mask_90``, ``spacing``
        (metres), ``spacing_bins``, ``orientation`` (degrees), ``n_peaks``, ``peak_gap``, ``peak_min``,
        ``hex_p2``, ``hex_p4``, ``hex_p6`` and ``hex_share`` (the SAC ring's angular Fourier power at orders
        2, 4, 6 as fractions of its angular variance, and ``p6 / (p2 + p4 + p6)``, on the ring of the
        unit's ``mask_60``; see :func:`gridstats.hexagonality`), ``n_fields``, ``coherence``,
        ``border``, ``border_cm``, ``border_dm``, ``spatial_info`` (bits per unit activation),
        ``mean_activation``, ``mvl``, ``preferred_direction`` (degrees), ``rayleigh_p``, the
        classification columns of :func:`classify`, and, when shuffles are given, ``*_p95``/``*_p99``
        per-unit thresholds. The schema metadata key ``gridstats`` holds JSON with the configuration,
        the thresholds, the shuffle seed and the package versions.
    """
    pos, act, single = split_samples(positions, activations)
    if single:
        act = act.reshape(-1, 1)
    s = ScoreSettings.from_keywords(settings, bins=bins, extent=extent, sigma=sigma, min_occupancy=min_occupancy,
                                    hd_bins=hd_bins, nan_mode=nan_mode, min_max=min_max,
                                    geometry=geometry).resolve(pos)  # fmt: skip
    ny, nx = s.bins
    ext = s.extent_of(pos)
    free = walls = None
    if s.geometry is not None:
        free = free_mask(s.geometry, ext, s.bins)
        # a square or rectangle keeps the standard border score (wall_distances' notes)
        walls = None if s.geometry.is_its_box else wall_distances(s.geometry, ext, s.bins, in_bins=True)
    # One pass over the activations bins them by place and, with headings, by direction.
    binnings = [(bin_index(pos, ext, ny, nx), ny * nx)]
    if headings is not None:
        hd = np.asarray(headings)
        if hd.shape != np.shape(positions)[:-1]:
            raise GridstatsInputError(
                f"expected headings of shape {np.shape(positions)[:-1]} to match positions, got {hd.shape}"
            )
        binnings.append((hd_index(hd.reshape(-1).astype(np.float64), s.hd_bins), s.hd_bins))
    dropped = int((binnings[0][0] < 0).sum())
    if dropped:
        warn(f"positions: {dropped} samples outside the extent {ext} or non-finite were dropped")
    results, sumsq = accumulate(act, binnings, sumsq_of=1 if headings is not None else None)
    if shuffle is not None:
        _check_shuffle_settings(shuffle, s)
    sums, counts = results[0]
    maps, occupancy = maps_from_sums(sums, counts, (ny, nx), sigma=s.sigma, min_occupancy=s.min_occupancy, act=act,
                                     free=free)  # fmt: skip
    U = maps.shape[0]
    if ny == nx:
        g = grid_scores(maps, extent=ext, nan_mode=s.nan_mode, min_max=s.min_max, with_hexagonality=True)
    else:
        # Gridness needs square maps (the annuli are discs of the SAC): NaN rather than an error, so the
        # other scores of a rectangular binning are still reported.
        warn(f"rate maps of {ny} x {nx} bins are not square: gridness, spacing and orientation are NaN")
        g = {k: np.full(U, np.nan) for k in ("score_60", "score_90", "mask_60", "mask_90", "spacing",
                                             "spacing_bins", "orientation", "peak_gap", "peak_min",
                                             "hex_p2", "hex_p4", "hex_p6", "hex_share")}  # fmt: skip
        g["n_peaks"] = np.zeros(U)
    cols: dict[str, NDArray[Any]] = {"unit": np.arange(U, dtype=np.int64)}
    cols.update(g)
    cols["n_peaks"] = g["n_peaks"].astype(np.int64)
    cols["n_fields"] = field_labels(maps)[1]
    cols["coherence"] = spatial_coherence(maps)
    cols.update(border_scores(maps, wall_distance=walls))
    cols["spatial_info"] = spatial_information(maps, occupancy)
    occ = occupancy if occupancy.ndim == 2 else occupancy
    with np.errstate(invalid="ignore", divide="ignore"):
        w = np.where(np.isfinite(maps), occ, 0)
        cols["mean_activation"] = np.nansum(maps * w, axis=(-2, -1)) / w.sum(axis=(-2, -1))
    if headings is not None:
        h = hd_from_sums(*results[1], s.hd_bins, sumsq=sumsq)
        cols["mvl"], cols["preferred_direction"], cols["rayleigh_p"] = h["mvl"], h["preferred"], h["rayleigh_p"]
    else:
        cols["mvl"] = cols["preferred_direction"] = cols["rayleigh_p"] = np.full(U, np.nan)
    t = Thresholds() if thresholds is None else thresholds
    cols.update(classify(cols, n_side=min(ny, nx), thresholds=t, null=null, shuffle=shuffle))
    if shuffle is not None:
        for name, per in shuffle["per_unit"].items():
            for p, v in per.items():
                cols[f"{name}_p{p}"] = np.asarray(v, dtype=np.float64)
    config = {**s.to_dict(), "n_samples": int(pos.shape[0]), "n_units": U}
    if s.geometry is not None:  # only then: a table without a geometry records what it always did
        config["geometry_shape"] = s.geometry.shape
    meta = {
        "config": config,
        "thresholds": dataclasses.asdict(t),
        "null": null,
        "shuffle": None if shuffle is None else {k: shuffle.get(k) for k in ("seed", "n_shuffles", "min_shift", "shifts",
                                                                       "settings")},
        "source": source,
        "versions": _versions(),
    }  # fmt: skip
    arrays = {k: pa.array(np.asarray(v)) for k, v in cols.items()}
    table = pa.table(arrays)
    return table.replace_schema_metadata({METADATA_KEY: json.dumps(_jsonable(meta)).encode()})
