"""Grid spacing, orientation and peak regularity from the peaks of spatial autocorrelograms."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._binning import bin_size
from ._validation import FloatArray, check_maps
from .autocorr import batch_size

__all__ = ["sac_peaks"]

PEAK_NAMES = ("spacing", "spacing_bins", "orientation", "n_peaks", "peak_gap", "peak_min")


def _row_nanmedian(x: FloatArray) -> FloatArray:
    """Median of the finite values of each row (np.nanmedian is slow on many short rows)."""
    srt = np.sort(x, axis=1)  # NaN sorts last
    k = np.isfinite(x).sum(axis=1)
    rows = np.arange(x.shape[0])
    # The two middle values (the same one when k is odd).
    lo = srt[rows, np.maximum(k - 1, 0) // 2]
    hi = srt[rows, np.minimum(k // 2, x.shape[1] - 1)]
    return np.where(k > 0, 0.5 * (lo + hi), np.nan)


def _is_local_max(x: FloatArray) -> NDArray[np.bool_]:
    """x >= each of its 8 neighbours (edges compare with -inf), for a (B, M, M) batch."""
    p = np.pad(x, ((0, 0), (1, 1), (1, 1)), constant_values=-np.inf)
    rows = np.maximum(np.maximum(p[:, :-2], p[:, 1:-1]), p[:, 2:])  # max over the 3 rows
    mx = np.maximum(np.maximum(rows[:, :, :-2], rows[:, :, 1:-1]), rows[:, :, 2:])
    return x >= mx


def _refine(filled: FloatArray, u: NDArray[np.intp], w: NDArray[np.intp], M: int) -> tuple[FloatArray, FloatArray]:
    """Sub-bin peak position (shift from the SAC centre, bins) from a parabola through each axis' 3 values."""
    r, c = np.divmod(w, M)
    n = (M + 1) // 2
    out = []
    for axis_r, axis_c, centre in ((1, 0, r), (0, 1, c)):
        lo = filled[u, np.clip(r - axis_r, 0, M - 1), np.clip(c - axis_c, 0, M - 1)]
        hi = filled[u, np.clip(r + axis_r, 0, M - 1), np.clip(c + axis_c, 0, M - 1)]
        mid = filled[u, r, c]
        den = lo - 2 * mid + hi
        with np.errstate(invalid="ignore", divide="ignore"):
            delta = np.where(np.isfinite(den) & (den < 0), 0.5 * (lo - hi) / den, 0.0)
        out.append(centre - (n - 1) + np.clip(delta, -0.5, 0.5))
    return out[0], out[1]


def peaks_batch(sac: FloatArray, bw: float, bh: float, min_distance: float, threshold: float,
                tolerance: float) -> tuple[FloatArray, ...]:  # fmt: skip
    """The six peaks of a (B, M, M) batch of SACs: the arrays of ``PEAK_NAMES``, each (B,) (see :func:`sac_peaks`).

    The batch kernel of :func:`sac_peaks`, shared with :func:`gridstats.grid_scores`: no input checks; ``bw``,
    ``bh`` are the bin width and height in metres (NaN: unknown).
    """
    B, M, _ = sac.shape
    # Search the central part only (shifts up to 3/4 of the map side): farther peaks rest on overlaps too
    # small to define a lattice, and the crop saves a third of the work.
    c = (M - 1) // 2
    half = min(c, int(np.ceil(0.75 * (c + 1))))
    sac = sac[:, c - half : c + half + 1, c - half : c + half + 1]
    B, M, _ = sac.shape
    n = (M + 1) // 2
    filled = np.where(np.isnan(sac), -np.inf, sac)
    off = np.arange(M) - (n - 1)
    dy, dx = np.meshgrid(off, off, indexing="ij")
    d_bins = np.hypot(dy, dx).ravel()
    d_m = np.hypot(dy * bh, dx * bw).ravel()
    # Rank by metric distance when the bin size is known (bins may not be square), by bins otherwise.
    rank = d_bins if np.isnan(bw) else d_m
    peak = (_is_local_max(filled) & (filled > threshold)).reshape(B, -1) & (d_bins >= min_distance)
    # A map has a few dozen peaks at most: sort just those, by (map, distance), and keep six per map.
    unit, where = np.nonzero(peak)
    order = np.lexsort((rank[where], unit))
    unit, where = unit[order], where[order]
    first = np.searchsorted(unit, np.arange(B))
    k = np.arange(unit.size) - first[unit]
    keep = k < 6
    u, w = unit[keep], where[keep]
    py, px = _refine(filled, u, w, M)
    db = np.full((B, 6), np.nan)
    dm = np.full((B, 6), np.nan)
    ang = np.full((B, 6), np.inf)
    db[u, k[keep]] = np.hypot(py, px)
    dm[u, k[keep]] = np.hypot(py * bh, px * bw)
    # Angles in metres when the bin size is known: with non-square bins an angle in bin units is wrong
    # (with square bins the two are the same).
    sy, sx = (1.0, 1.0) if np.isnan(bw) else (bh, bw)
    ang[u, k[keep]] = np.degrees(np.arctan2(py * sy, px * sx)) % 360.0
    val = np.full((B, 6), np.nan)
    val[unit[keep], k[keep]] = sac.reshape(B, -1)[unit[keep], where[keep]]
    found = np.isfinite(db)
    enough = found.sum(axis=1) >= 3
    six = found.all(axis=1)
    # Largest departure of the angular gaps between successive peaks from 60 degrees (hexagonal order).
    srt = np.sort(np.where(six[:, None], ang, 0.0), axis=1)
    gaps = np.diff(srt, axis=1, append=srt[:, :1] + 360.0)
    peak_gap = np.where(six, np.abs(gaps - 60.0).max(axis=1), np.nan)
    peak_min = np.where(six, np.nanmin(np.where(six[:, None], val, 0.0), axis=1), np.nan)
    med = np.full(B, np.nan)
    spacing = np.full(B, np.nan)
    if enough.any():
        med[enough] = _row_nanmedian(db[enough])
        if not np.isnan(bw):
            spacing[enough] = _row_nanmedian(dm[enough])
    # Peaks at a common distance: in metres when known (non-square bins stretch distances in bins).
    dist, mid = (db, med) if np.isnan(bw) else (dm, spacing)
    with np.errstate(invalid="ignore"):
        n_peaks = (np.abs(dist - mid[:, None]) <= tolerance * mid[:, None]).sum(axis=1)
    orientation = np.where(enough, ang.min(axis=1), np.nan)
    return spacing, med, orientation, n_peaks.astype(np.float64), peak_gap, peak_min


def sac_peaks(sac: ArrayLike, *, extent: ArrayLike | None = None, n_bins: tuple[int, int] | None = None,
              min_distance: float = 2.0, threshold: float = 0.0, tolerance: float = 0.25) -> dict[str, FloatArray]:  # fmt: skip
    """Spacing, orientation and peak count from the six SAC peaks nearest the centre.

    Parameters
    ----------
    sac : (..., M, M) float array
    extent : ((xmin, xmax), (ymin, ymax)) metres, optional, keyword-only
        Arena of the rate maps; with it the spacing is also given in metres.
    n_bins : (ny, nx) ints, optional, keyword-only
        Bins of the rate maps (default ``((M + 1) / 2,) * 2``); with ``extent`` it gives the bin size.
    min_distance : float, bins, keyword-only
        Local maxima nearer the centre than this are the central peak's shoulders and are ignored. Default 2.
    threshold : float, keyword-only
        A peak is a bin that is the maximum of its 3 x 3 neighbourhood with a SAC value above this. Default 0.
    tolerance : float, keyword-only
        ``n_peaks`` counts the six nearest peaks whose distance is within ``1 +- tolerance`` of their
        median distance. Default 0.25.

    Returns
    -------
    peaks : dict of (...) float arrays
        ``spacing_bins`` (median distance of the six nearest peaks, bins), ``spacing`` (the same in metres,
        NaN without ``extent``), ``orientation`` (degrees in [0, 360): the smallest angle, counter-clockwise
        from +x, of the six peaks; in [0, 60) for a hexagonal grid), ``n_peaks`` (0..6), ``peak_gap``
        (degrees: the largest departure from 60 of the angle between successive peaks of the six; 0 for a
        perfect hexagon) and ``peak_min`` (the smallest SAC value at the six). Spacing and orientation are
        NaN, and ``n_peaks`` 0, when fewer than 3 peaks are found; ``peak_gap`` and ``peak_min`` need six.

    Notes
    -----
    Peak positions are refined to a fraction of a bin with a parabola through the three values along
    each axis, which brings the orientation of fine grids to within ~2 degrees. With ``extent``, peaks
    are ranked, angles measured and ``n_peaks`` counted in metres, so non-square bins (a rectangular
    arena on square-count bins) give the true orientation.
    """
    s = check_maps(sac, name="sac")
    M = s.shape[-1]
    n = (M + 1) // 2
    bw, bh = bin_size(extent, (n, n) if n_bins is None else n_bins)
    lead = s.shape[:-2]
    flat = s.reshape(-1, M, M)
    res = [np.empty(flat.shape[0]) for _ in range(len(PEAK_NAMES))]
    step = batch_size(M)
    for start in range(0, flat.shape[0], step):
        part = peaks_batch(flat[start : start + step], bw, bh, min_distance, threshold, tolerance)
        for r, p in zip(res, part, strict=True):
            r[start : start + step] = p
    return {k: r.reshape(lead) for k, r in zip(PEAK_NAMES, res, strict=True)}


