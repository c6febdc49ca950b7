"""Null distributions: circular shifts of the activations against the trajectory, or a null network's units."""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._binning import bin_index, split_samples
from ._validation import FloatArray, GridstatsInputError, GridstatsWarning
from .fields import border_scores
from .geometry import Geometry, free_mask, wall_distances
from .gridness import grid_scores
from .headdirection import hd_scores
from .information import spatial_information
from .ratemaps import binned_sums, maps_from_sums
from .settings import ScoreSettings

__all__ = ["shuffle_thresholds", "null_thresholds", "merge_null_thresholds", "NULL_SCORES", "NullThresholds"]

# Population thresholds: score name -> percentile -> bar (what null_thresholds returns).
NullThresholds = dict[str, dict[int, float]]

# Scores that get a null threshold (a unit is classified by the first three and "mvl").
NULL_SCORES = ("score_60", "score_90", "border", "mvl", "spatial_info")


def _percentiles(x: FloatArray, percentiles: Sequence[float], axis: int | None = None) -> dict[int, Any]:
    with np.errstate(invalid="ignore"):
        finite = np.isfinite(x).any(axis=axis) if axis is not None else np.isfinite(x).any()
        if not np.any(finite):
            shape = () if axis is None else np.delete(np.shape(x), axis)
            return {int(p): np.full(shape, np.nan) for p in percentiles}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN units give NaN, as they should
            return {int(p): np.nanpercentile(x, p, axis=axis) for p in percentiles}


def shuffle_thresholds(
    positions: ArrayLike,
    headings: ArrayLike | None,
    activations: ArrayLike,
    *,
    n_shuffles: int = 100,
    min_shift: int | None = None,
    seed: int = 0,
    settings: ScoreSettings | None = None,
    bins: int | tuple[int, int] = 32,
    extent: ArrayLike | None = None,
    sigma: float = 0.0,
    min_occupancy: int = 1,
    hd_bins: int = 36,
    nan_mode: str = "exclude",
    min_max: bool = False,
    geometry: Geometry | None = None,
    percentiles: Sequence[float] = (95, 99),
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Per-unit and population null thresholds from circularly shifted activations.

    Each shuffle shifts the activation time series of every unit by the same random lag (at least
    ``min_shift`` samples either way) against the positions and headings, which destroys the spatial
    relation but keeps each unit's temporal structure; all scores are then recomputed.

    Parameters
    ----------
    positions : (..., 2) float array, metres
    headings : (...) float array, radians, or None
    activations : (..., U) float array
        As for :func:`gridstats.score`; ``(N, steps, ...)`` input is shifted along the concatenated samples.
    n_shuffles : int, keyword-only
        Default 100.
    min_shift : int, samples, keyword-only
        Smallest lag; default 5 % of the samples.
    seed : int, keyword-only
        Seed of the ``numpy.random.Generator`` drawing the lags; returned with them. Default 0.
    settings : ScoreSettings, optional, keyword-only
        The rate-map, head-direction and gridness options in one object, instead of the eight keywords below.
    bins, extent, sigma, min_occupancy, hd_bins, nan_mode, min_max, geometry : keyword-only
        Rate maps and gridness exactly as for :func:`gridstats.score`, which must be given the same
        values (it checks the ``settings`` recorded here): a null built from unsmoothed maps would
        judge smoothed scores against the wrong bar.
    percentiles : sequence of floats, keyword-only
        Default (95, 99).
    progress : callable(done, total), optional, keyword-only
        Called after each shuffle.

    Returns
    -------
    thresholds : dict
        ``per_unit[score][p]`` (U,) and ``population[score][p]`` (float) for each score in
        ``NULL_SCORES``, with ``seed``, ``n_shuffles``, ``min_shift``, the ``shifts`` used and the
        ``settings`` (bins, extent, sigma, min_occupancy, hd_bins, nan_mode, min_max, and geometry when there is
        one) of the null maps.
    """
    pos, act, _ = split_samples(positions, activations)
    T = pos.shape[0]
    if int(n_shuffles) < 1:
        raise GridstatsInputError(f"expected n_shuffles >= 1, got {n_shuffles!r}")
    min_shift = max(1, T // 20) if min_shift is None else int(min_shift)
    if T < 2:
        raise GridstatsInputError(f"expected at least 2 samples to shuffle, got {T}")
    if not 1 <= min_shift <= T // 2:
        raise GridstatsInputError(f"expected 1 <= min_shift <= {T // 2} samples (half the recording), got {min_shift}")
    if seed is None:
        raise GridstatsInputError("expected an int seed (it is recorded with the thresholds), got None")
    rng = np.random.default_rng(int(seed))
    shifts = rng.integers(min_shift, T - min_shift + 1, size=int(n_shuffles))
    s = ScoreSettings.from_keywords(settings, bins=bins, extent=extent, sigma=sigma, min_occupancy=min_occupancy,
                                    hd_bins=hd_bins, nan_mode=nan_mode, min_max=min_max,
                                    geometry=geometry).resolve(pos)  # fmt: skip
    (ny, nx), ext = s.bins, s.extent_of(pos)
    walls: tuple[NDArray[np.bool_], FloatArray | None] | None = None
    if s.geometry is not None:  # rasterised once for every shuffle; a box keeps the standard border score
        walls = free_mask(s.geometry, ext, s.bins), (
            None if s.geometry.is_its_box else wall_distances(s.geometry, ext, s.bins, in_bins=True))
    index = bin_index(pos, ext, ny, nx)
    hd = None if headings is None else np.asarray(headings, dtype=np.float64).reshape(-1)
    null = {k: np.full((int(n_shuffles), act.shape[1]), np.nan) for k in NULL_SCORES}
    with warnings.catch_warnings():
        # Degenerate maps warn once when the real data are scored, not once per shuffle.
        warnings.simplefilter("ignore", GridstatsWarning)
        for i, lag in enumerate(shifts):
            _one_shuffle(i, int(lag), index, act, s, hd, null, walls)
            if progress is not None:
                progress(i + 1, int(n_shuffles))
    return {
        "seed": int(seed),
        "n_shuffles": int(n_shuffles),
        "min_shift": min_shift,
        "shifts": shifts,
        "settings": s.to_dict(),
        "per_unit": {k: _percentiles(v, percentiles, axis=0) for k, v in null.items()},
        "population": {k: {p: float(t) for p, t in _percentiles(v, percentiles).items()} for k, v in null.items()},
    }


def _one_shuffle(i: int, lag: int, index: NDArray[np.int64], act: NDArray[np.floating], s: ScoreSettings,
                 hd: FloatArray | None, null: dict[str, FloatArray],
                 walls: tuple[NDArray[np.bool_], FloatArray | None] | None = None) -> None:  # fmt: skip
    """Scores of shuffle ``i`` (``lag`` samples) into row ``i`` of each array in ``null``; ``walls``: the free
    mask and the wall distances (bins) of the geometry, when there is one."""
    (ny, nx), ext = s.bins, s.extent
    # Pair activation t with position t + lag: roll the bin index rather than copy the activations.
    sums, counts = binned_sums(np.roll(index, -lag), act, ny * nx)
    # The same map builder and options as score(), so the null matches the scores it judges.
    free, wall_distance = (None, None) if walls is None else walls
    maps, occ = maps_from_sums(sums, counts, (ny, nx), min_occupancy=s.min_occupancy, sigma=s.sigma, free=free)
    if ny == nx:  # as in score(): non-square maps have no gridness (their rows stay NaN)
        g = grid_scores(maps, extent=ext, nan_mode=s.nan_mode, min_max=s.min_max)
        null["score_60"][i] = g["score_60"]
        null["score_90"][i] = g["score_90"]
    null["border"][i] = border_scores(maps, wall_distance=wall_distance)["border"]
    null["spatial_info"][i] = spatial_information(maps, occ)
    if hd is not None:
        null["mvl"][i] = hd_scores(np.roll(hd, -lag), act, bins=s.hd_bins, rayleigh=False)["mvl"]


def merge_null_thresholds(a: NullThresholds, b: NullThresholds) -> NullThresholds:
    """The stricter of two :func:`null_thresholds` results: per score and percentile the larger bar (a score
    present in one only keeps its bar)."""
    out = {k: dict(v) for k, v in a.items()}
    for k, bars in b.items():
        mine = out.setdefault(k, {})
        for p, t in bars.items():
            # fmax ignores a NaN (a null with no finite score), so it never lowers or erases a bar
            mine[p] = float(np.fmax(mine[p], t)) if p in mine else t
    return out


def null_thresholds(table: Any, *, percentiles: Sequence[float] = (95, 99)) -> NullThresholds:
    """Population thresholds from the scores of a null network (for example the untrained model).

    Parameters
    ----------
    table : pyarrow.Table or mapping of (U,) arrays
        Output of :func:`gridstats.score` on the null activations.
    percentiles : sequence of floats, keyword-only

    Returns
    -------
    thresholds : dict
        ``thresholds[score][p]`` (float) for each score in ``NULL_SCORES`` present in ``table``.
    """
    cols = table.column_names if hasattr(table, "column_names") else list(table)
    out = {}
    for k in NULL_SCORES:
        if k in cols:
            v = np.asarray(table[k], dtype=np.float64)
            out[k] = {p: float(t) for p, t in _percentiles(v, percentiles).items()}
    return out
