"""Firing fields, border scores (Solstad et al. 2008) and spatial coherence (Muller & Kubie 1989).

Rates must be non-negative for fields and weights to make sense; a map with negative values (a linear
readout, for instance) is shifted so that its minimum is 0 first (see :func:`nonnegative`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from ._validation import FloatArray, GridstatsInputError, check_maps

__all__ = ["nonnegative", "field_labels", "border_scores", "spatial_coherence"]

_FOUR_CONNECTED = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)


def nonnegative(maps: ArrayLike) -> FloatArray:
    """Shift each map with a negative value so that its minimum is 0; others are returned unchanged.

    Parameters
    ----------
    maps : (..., ny, nx) float array

    Returns
    -------
    rates : (..., ny, nx) float64 array
    """
    maps = np.asarray(maps, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        lo = np.nanmin(np.where(np.isnan(maps), np.inf, maps), axis=(-2, -1), keepdims=True)
    lo = np.where(np.isfinite(lo) & (lo < 0), lo, 0.0)
    return maps - lo


def field_labels(maps: ArrayLike, *, threshold: float = 0.3, min_area: float = 0.005,
                 max_area: float = 1.0) -> tuple[NDArray[np.int64], NDArray[np.int64]]:  # fmt: skip
    """Label the firing fields of each map.

    A field is a 4-connected group of visited bins whose rate is at least ``threshold`` times the map's
    peak rate and which covers at least ``min_area`` and at most ``max_area`` of the map's bins.

    Parameters
    ----------
    maps : (..., ny, nx) float array
        Rate maps, NaN where unvisited (made non-negative with :func:`nonnegative`).
    threshold : float, keyword-only
        Fraction of the peak rate. Default 0.3 (Solstad et al. 2008).
    min_area : float, keyword-only
        Smallest field as a fraction of the ``ny * nx`` bins. Default 0.005 (5 bins at 32 x 32), small
        enough for the fields of fine grids; :func:`border_scores` uses Solstad's larger 0.02.
    max_area : float, keyword-only
        Largest field as a fraction of the ``ny * nx`` bins. Default 1 (no limit); :func:`border_scores`
        uses 0.5.

    Returns
    -------
    labels : (..., ny, nx) int array
        0 outside fields, 1..k numbering each map's fields from 1.
    n_fields : (...) int array
    """
    if not 0 < threshold < 1:
        raise GridstatsInputError(f"expected threshold in (0, 1), got {threshold!r}")
    if not 0 <= min_area < 1:
        raise GridstatsInputError(f"expected min_area in [0, 1) (fraction of the map), got {min_area!r}")
    if not min_area < max_area <= 1:
        raise GridstatsInputError(f"expected max_area in (min_area, 1] (fraction of the map), got {max_area!r}")
    r = nonnegative(check_maps(maps))
    lead, (ny, nx) = r.shape[:-2], r.shape[-2:]
    r = r.reshape(-1, ny, nx)
    with np.errstate(invalid="ignore"):
        peak = np.nanmax(np.where(np.isnan(r), -np.inf, r), axis=(-2, -1))
        inside = (r >= threshold * peak[:, None, None]) & (peak > 0)[:, None, None]
    structure = np.zeros((3, 3, 3), dtype=bool)
    structure[1] = _FOUR_CONNECTED  # no connection across units
    lab, n = ndimage.label(inside, structure=structure)
    area = np.bincount(lab.ravel(), minlength=n + 1)
    big = (area >= max(1.0, min_area * ny * nx)) & (area <= max_area * ny * nx)
    big[0] = False
    unit = np.zeros(n + 1, dtype=np.int64)
    # Labels are numbered in raster order, so each label's first bin tells its unit.
    first = ndimage.minimum(np.arange(lab.size).reshape(lab.shape) // (ny * nx), lab, np.arange(1, n + 1))
    unit[1:] = np.asarray(first, dtype=np.int64)
    # Renumber the kept fields 1..k within each unit.
    kept = np.flatnonzero(big)
    new = np.zeros(n + 1, dtype=np.int64)
    if kept.size:
        u = unit[kept]
        start = np.searchsorted(u, u)  # kept labels are increasing, so units are sorted
        new[kept] = np.arange(kept.size) - start + 1
    labels = new[lab]
    n_fields = np.bincount(unit[kept], minlength=r.shape[0])
    return labels.reshape(*lead, ny, nx), n_fields.reshape(lead)


def border_scores(maps: ArrayLike, *, threshold: float = 0.3, min_area: float = 0.02, max_area: float = 0.5,
                  wall_distance: ArrayLike | None = None) -> dict[str, FloatArray]:  # fmt: skip
    """Border score of each map (Solstad et al. 2008).

    Parameters
    ----------
    maps : (..., ny, nx) float array
        Rate maps covering the whole arena, NaN where unvisited. The walls are the edges of each map's visited
        region: its first and last visited row and column (the map edges when every bin is visited), since an
        agent's centre never reaches the wall itself; or, with ``wall_distance``, the real walls.
    threshold : float, keyword-only
        Field threshold, fraction of the peak rate (see :func:`field_labels`). Default 0.3.
    min_area : float, keyword-only
        Smallest field, fraction of the map's bins. Default 0.02 (200 cm² of a 1 m² box, as in Solstad et
        al. 2008; 21 bins at 32 x 32).
    max_area : float, keyword-only
        Largest field, fraction of the map's bins. Default 0.5. Larger "fields" are ignored: an untuned
        map whose values vary little (or a signed map, once shifted to a minimum of 0) is above 0.3 of
        its peak almost everywhere, and one field covering the arena has C_M = 1 and d_m ~ 1/3, hence
        b ~ 0.5, the border bar. Solstad's border fields cover a small part of the box.
    wall_distance : (n_walls, ny, nx) float array, bins, optional, keyword-only
        Distance from each bin centre to each real wall (:func:`gridstats.geometry.wall_distances` with
        ``in_bins=True``), instead of the edges of the visited region. The agent's centre stays away from the
        walls, so for each map a wall's bins are the visited bins less than one bin farther from it than where
        the visited region begins along it, ``Dmin_w``: the distance that 2 % of the visited bins nearer that
        wall than any other lie within (the nearest one where there are fewer than 25; a few bins that the
        agent reached once, rubbing the wall, must not stand for the whole wall); a bin's distance to the walls
        is ``min_w(max(D_w - Dmin_w, 0)) + 0.5`` (``D_w`` its distance to wall w), so the wall's bins are 0.5
        to 1.5 bin away; d_m divides by the largest such distance over the visited bins plus 0.5 bin. On a rectangle with
        one wall per side this is the default computation (to rounding) for an even number of visited rows and
        columns (for an odd number the divisor is half a bin larger).

    Returns
    -------
    scores : dict of (...) float64 arrays
        ``border`` = (C_M - d_m) / (C_M + d_m) in [-1, 1]; ``border_cm``, C_M, the largest fraction of one
        wall's visited bins covered by one field; ``border_dm``, d_m, the rate-weighted mean distance of
        the field bins to the nearest wall (from the bin centre, so an edge bin is 0.5 bin away) divided by
        half the shorter side of the visited region (in bins; with ``wall_distance``, see there). NaN for maps
        without a field and for constant maps.

    References
    ----------
    Solstad, Boccara, Kropff, Moser & Moser (2008) Representation of geometric borders in the entorhinal
    cortex. Science 322, 1865-1868.
    """
    r = nonnegative(check_maps(maps))
    lead, (ny, nx) = r.shape[:-2], r.shape[-2:]
    r = r.reshape(-1, ny, nx)
    labels, n_fields = field_labels(r, threshold=threshold, min_area=min_area, max_area=max_area)
    U = r.shape[0]
    kmax = int(n_fields.max()) if U else 0
    visited = np.isfinite(r)
    if wall_distance is None:
        cm, dist, half = _edge_walls(labels, visited, kmax)
    else:
        cm, dist, half = _real_walls(labels, visited, kmax, _check_wall_distance(wall_distance, (ny, nx)))
    w = np.where(labels > 0, np.nan_to_num(r), 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        dm = (w * dist).sum(axis=(-2, -1)) / w.sum(axis=(-2, -1)) / half
        b = (cm - dm) / (cm + dm)
    # A flat map is one "field" over everything; its score says nothing about borders.
    with np.errstate(invalid="ignore"):
        flat = ~(np.nanmax(np.where(np.isnan(r), -np.inf, r), axis=(-2, -1)) > np.nanmin(np.where(np.isnan(r), np.inf, r), axis=(-2, -1)))
    none = (n_fields == 0) | flat
    for a in (b, cm, dm):
        a[none] = np.nan
    return {"border": b.reshape(lead), "border_cm": cm.reshape(lead), "border_dm": dm.reshape(lead)}


def _edge_walls(labels: NDArray[np.int64], visited: NDArray[np.bool_],
                kmax: int) -> tuple[FloatArray, FloatArray, FloatArray]:  # fmt: skip
    """C_M (U,), each bin's distance to the nearest wall (U, ny, nx) and d_m's divisor (U,), in bins, with the
    edges of each map's visited region as the walls."""
    U, ny, nx = visited.shape
    # The walls are the edges of the visited region, not of the map: a robot's centre stays half its body away
    # from a wall (0.41 m for the Husky, the outer two bins of a 32-bin map of the 6.4 m arena), so the map's
    # outer rows and columns are never visited and no field could ever touch them.
    rows, cols = np.asarray(visited.any(axis=2)), np.asarray(visited.any(axis=1))
    top, bottom = _first_true(rows), ny - 1 - _first_true(rows[:, ::-1])
    left, right = _first_true(cols), nx - 1 - _first_true(cols[:, ::-1])
    u = np.arange(U)
    cm = np.zeros(U)
    for edge_lab, edge_vis in (
        (labels[u, top, :], visited[u, top, :]),
        (labels[u, bottom, :], visited[u, bottom, :]),
        (labels[u, :, left], visited[u, :, left]),
        (labels[u, :, right], visited[u, :, right]),
    ):
        # Bins of each (unit, field) on this wall, divided by the wall's visited bins.
        key = (u[:, None] * (kmax + 1) + edge_lab).ravel()
        counts = np.bincount(key, minlength=U * (kmax + 1)).reshape(U, kmax + 1)[:, 1:]
        n_wall = edge_vis.sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            cov = np.where(n_wall[:, None] > 0, counts / n_wall[:, None], 0.0)
        if kmax:
            cm = np.maximum(cm, cov.max(axis=1))
    # distance of each bin centre to the nearest wall of its map's visited region (an edge bin is 0.5 bin away)
    iy = np.arange(ny)[None, :, None] + 0.5
    ix = np.arange(nx)[None, None, :] + 0.5
    dist = np.minimum(np.minimum(iy - top[:, None, None], bottom[:, None, None] + 1 - iy),
                      np.minimum(ix - left[:, None, None], right[:, None, None] + 1 - ix))
    half = np.minimum(bottom - top + 1, right - left + 1) / 2
    return cm, dist, half


def _check_wall_distance(wall_distance: ArrayLike, shape: tuple[int, int]) -> FloatArray:
    d = np.asarray(wall_distance, dtype=np.float64)
    if d.ndim != 3 or d.shape[1:] != shape or d.shape[0] < 1:
        raise GridstatsInputError(f"expected wall_distance of shape (n_walls, {shape[0]}, {shape[1]}) like the maps, "
                                  f"got {d.shape}")  # fmt: skip
    if not (np.isfinite(d) & (d >= 0)).all():
        raise GridstatsInputError("expected wall_distance to hold finite distances >= 0 (bins), got "
                                  f"{int((~(np.isfinite(d) & (d >= 0))).sum())} other values")  # fmt: skip
    return d


# A bin "within one bin" of a wall's nearest visited bin is less than 1 bin farther; rounding of the distances
# (~1e-15 bin) must not let the next row of a straight wall in.
_ONE_BIN = 1.0 - 1e-9


def _real_walls(labels: NDArray[np.int64], visited: NDArray[np.bool_], kmax: int,
                wall_distance: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:  # fmt: skip
    """As :func:`_edge_walls`, against the real walls (``wall_distance`` (W, ny, nx), bins)."""
    U = visited.shape[0]
    u = np.arange(U)
    cm = np.zeros(U)
    dist = np.full(visited.shape, np.inf)
    key_all = u[:, None, None] * (kmax + 1) + labels
    owner = np.argmin(wall_distance, axis=0)  # (ny, nx): the wall each bin is nearest
    for w, d in enumerate(wall_distance):  # one wall at a time: temporaries stay (U, ny, nx) whatever the walls
        dw = np.where(visited, d, np.inf)
        nearest = _wall_edge(np.where(owner == w, dw, np.inf))
        with np.errstate(invalid="ignore"):
            rel = dw - nearest[:, None, None]  # inf where unvisited, NaN in an empty map
            on_wall = rel < _ONE_BIN
        counts = np.bincount(key_all[on_wall], minlength=U * (kmax + 1)).reshape(U, kmax + 1)[:, 1:]
        n_wall = on_wall.sum(axis=(-2, -1))
        with np.errstate(invalid="ignore", divide="ignore"):
            cov = np.where(n_wall[:, None] > 0, counts / n_wall[:, None], 0.0)
        if kmax:
            cm = np.maximum(cm, cov.max(axis=1))
        dist = np.fmin(dist, np.maximum(rel, 0.0) + 0.5)
    dist = np.where(visited, dist, 0.0)  # unvisited bins carry no weight; 0 keeps 0 * distance finite
    half = np.where(visited, dist, -np.inf).max(axis=(-2, -1)) + 0.5
    return cm, dist, half


#: The share of the visited bins nearest a wall that may lie nearer it than the band its bins start (see
#: :func:`_wall_edge`).
_STRAY = 0.02


def _wall_edge(dw: FloatArray) -> FloatArray:
    """Where each map's visited bins begin along one wall (U,), in bins: the distance that ``_STRAY`` of the
    visited bins nearest that wall (``dw`` (U, ny, nx), inf elsewhere) lie nearer than, at least the nearest.

    The nearest visited bin alone would let a few bins that a robot reached once, rubbing the wall, stand for the
    wall: a field over those one or two bins would cover "the whole wall" (C_M = 1) and every bin of the map
    would seem a bin farther from it than it is.
    """
    flat = np.sort(dw.reshape(dw.shape[0], -1), axis=1)
    n = np.isfinite(flat).sum(axis=1)
    k = np.clip(np.round(_STRAY * n).astype(np.intp), 0, np.maximum(n - 1, 0))
    return flat[np.arange(len(flat)), k]


def _first_true(mask: NDArray[np.bool_]) -> NDArray[np.intp]:
    """Index of the first True along the last axis of (U, n), 0 where there is none."""
    return np.asarray(np.argmax(mask, axis=-1))


def spatial_coherence(maps: ArrayLike) -> FloatArray:
    """Spatial coherence: correlation of each bin's rate with the mean of its visited neighbours.

    Parameters
    ----------
    maps : (..., ny, nx) float array
        Rate maps, NaN where unvisited.

    Returns
    -------
    coherence : (...) float64 array
        Pearson r, over the visited bins with at least one visited neighbour (of 8), between the bin's value
        and its neighbours' mean. Near 0 for pixel noise, near 1 for smooth maps. NaN for maps with fewer
        than 3 such bins or no variance. (Muller & Kubie 1989 report the Fisher z of this r.)

    References
    ----------
    Muller & Kubie (1989) The firing of hippocampal place cells predicts the future position of freely
    moving rats. J. Neurosci. 9, 4101-4110.
    """
    m = check_maps(maps)
    lead, (ny, nx) = m.shape[:-2], m.shape[-2:]
    m = m.reshape(-1, ny, nx)
    valid = np.isfinite(m)
    v = np.where(valid, m, 0.0)
    pad_v = np.pad(v, ((0, 0), (1, 1), (1, 1)))
    pad_c = np.pad(valid.astype(np.float64), ((0, 0), (1, 1), (1, 1)))
    s = np.zeros_like(v)
    c = np.zeros_like(v)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dy or dx:
                s += pad_v[:, 1 + dy : 1 + dy + ny, 1 + dx : 1 + dx + nx]
                c += pad_c[:, 1 + dy : 1 + dy + ny, 1 + dx : 1 + dx + nx]
    use = valid & (c > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        nb = np.where(use, s / c, 0.0)
        k = use.sum(axis=(-2, -1))
        a = np.where(use, v, 0.0)
        ma = a.sum(axis=(-2, -1)) / k
        mb = nb.sum(axis=(-2, -1)) / k
        da = np.where(use, a - ma[:, None, None], 0.0)
        db = np.where(use, nb - mb[:, None, None], 0.0)
        r = (da * db).sum(axis=(-2, -1)) / np.sqrt((da * da).sum(axis=(-2, -1)) * (db * db).sum(axis=(-2, -1)))
    r[k < 3] = np.nan
    return r.reshape(lead)
