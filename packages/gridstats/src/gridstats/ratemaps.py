"""Rate maps: mean activation per spatial bin, for all units in one pass.

Convention: a rate map has shape ``(units, ny, nx)``; the row index is the y bin (increasing y) and the column
index is the x bin (increasing x), i.e. ``maps[u, iy, ix]``. Plot with ``imshow(origin="lower")`` to see the
arena with y pointing up.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage, sparse

from ._binning import bin_index, default_extent, split_samples
from ._validation import FloatArray, check_positive, warn
from .geometry import Geometry, free_mask
from .settings import ScoreSettings

__all__ = ["ratemaps", "default_extent", "smooth_maps", "binned_sums", "accumulate"]

# Samples per chunk in the binning pass: bounds the temporaries to a few MB per unit axis and keeps the
# float32 partial sums short (about 16 samples per bin at 32 x 32 bins).
_CHUNK_SAMPLES = 16384


def binned_sums(index: NDArray[np.integer], values: NDArray[np.floating],
                n_bins: int) -> tuple[FloatArray, NDArray[np.int64]]:  # fmt: skip
    """Per-bin sums of every column of ``values`` and per-bin sample counts.

    Parameters
    ----------
    index : (T,) int array
        Bin of each sample in ``[0, n_bins)``; negative entries are skipped.
    values : (T, U) float array
    n_bins : int

    Returns
    -------
    sums : (U, n_bins) float64 array
    counts : (U, n_bins) or (n_bins,) int array
        Samples per bin; per unit only when ``values`` holds non-finite entries (those are skipped).
    """
    [(sums, counts)], _ = accumulate(values, [(index, n_bins)])
    return sums, counts


def accumulate(
    values: NDArray[np.floating], binnings: Sequence[tuple[NDArray[np.integer], int]], *, sumsq_of: int | None = None
) -> tuple[list[tuple[FloatArray, NDArray[np.int64]]], FloatArray | None]:
    """Bin every unit under several binnings in one pass over ``values``.

    Parameters
    ----------
    values : (T, U) float array
    binnings : list of ((T,) int array, int)
        (bin index of each sample, number of bins); negative indices are skipped.
    sumsq_of : int, optional
        Also return, per unit, the sum of squared values over the samples kept by ``binnings[sumsq_of]``.

    Returns
    -------
    results : list of (sums (U, n_bins) float64, counts (n_bins,) or (U, n_bins) int)
    sumsq : (U,) float64 array or None

    Notes
    -----
    Each chunk of samples is one sparse one-hot (bins x samples) product, with one row block per
    binning, so a (T, U) array is read once whatever the number of binnings. float32 input is summed in
    float32 within a chunk (at most ``_CHUNK_SAMPLES`` samples) and in float64 across chunks, which avoids
    a float64 copy of the whole array.
    """
    T, U = values.shape
    offsets = np.cumsum([0] + [nb for _, nb in binnings])
    total = int(offsets[-1])
    dtype = np.float32 if values.dtype == np.float32 else np.float64
    sums = np.zeros((total, U))
    bad_sums = None
    sumsq = None if sumsq_of is None else np.zeros(U)
    sumsq_index = None if sumsq_of is None else binnings[sumsq_of][0]
    counts = [np.bincount(idx[idx >= 0], minlength=nb) for idx, nb in binnings]
    for start in range(0, T, _CHUNK_SAMPLES):
        val = values[start : start + _CHUNK_SAMPLES]
        if val.dtype != dtype:
            val = val.astype(dtype)
        row_parts, col_parts = [], []
        for (idx, _), off in zip(binnings, offsets[:-1], strict=True):
            i = idx[start : start + _CHUNK_SAMPLES]
            keep = np.flatnonzero(i >= 0)
            row_parts.append(i[keep] + off)
            col_parts.append(keep)
        rows, cols = np.concatenate(row_parts), np.concatenate(col_parts)
        onehot = sparse.csr_matrix((np.ones(rows.size, dtype), (rows, cols)), shape=(total, val.shape[0]))
        bad = ~np.isfinite(val)
        if bad.any():
            val = np.where(bad, 0, val)
            b = onehot @ bad.astype(dtype)
            bad_sums = b if bad_sums is None else bad_sums + b
        sums += onehot @ val
        if sumsq is not None and sumsq_index is not None:
            i = sumsq_index[start : start + _CHUNK_SAMPLES]
            v = val if (i >= 0).all() else val[i >= 0]
            sumsq += np.einsum("tu,tu->u", v, v, dtype=np.float64)
    out = []
    for k, off in enumerate(offsets[:-1]):
        c = counts[k]
        if bad_sums is not None:
            c = c[None, :] - np.rint(bad_sums[off : offsets[k + 1]].T).astype(np.int64)
        out.append((sums[off : offsets[k + 1]].T, c))
    return out, sumsq


def smooth_maps(maps: ArrayLike, *, sigma: float) -> FloatArray:
    """Gaussian smoothing that ignores unvisited (NaN) bins and keeps them NaN.

    Each visited bin becomes the Gaussian-weighted mean of the visited bins around it (normalised
    convolution), so the empty bins neither pull values towards zero nor spread NaN.

    Parameters
    ----------
    maps : (..., ny, nx) float array
    sigma : float
        Standard deviation of the Gaussian kernel, in bins; 0 returns the maps unchanged.

    Returns
    -------
    smoothed : (..., ny, nx) float64 array
    """
    sigma = check_positive(sigma, name="sigma", allow_zero=True)
    maps = np.asarray(maps, dtype=np.float64)
    if sigma == 0:
        return maps.copy()
    valid = np.isfinite(maps)
    s = (0,) * (maps.ndim - 2) + (sigma, sigma)
    num = ndimage.gaussian_filter(np.where(valid, maps, 0.0), s, mode="constant")
    den = ndimage.gaussian_filter(valid.astype(np.float64), s, mode="constant")
    with np.errstate(invalid="ignore", divide="ignore"):
        out = num / den
    out[~valid] = np.nan
    return out


def ratemaps(
    positions: ArrayLike,
    activations: ArrayLike,
    *,
    settings: ScoreSettings | None = None,
    bins: int | tuple[int, int] = 32,
    extent: ArrayLike | None = None,
    sigma: float = 0.0,
    min_occupancy: int = 1,
    geometry: Geometry | None = None,
    return_occupancy: bool = False,
) -> FloatArray | tuple[FloatArray, NDArray[np.integer]]:
    """Mean activation of every unit in each spatial bin.

    Parameters
    ----------
    positions : (..., 2) float array, metres
        x, y of each sample; the leading shape is ``(T,)`` or ``(N, steps)``.
    activations : (..., U) or (...) float array
        Activation of each unit at each sample, with the same leading shape as ``positions``. Without
        the unit axis a single map is returned.
    settings : ScoreSettings, optional, keyword-only
        Binning, extent, smoothing, occupancy and geometry in one object (:class:`gridstats.ScoreSettings`; its
        head-direction and gridness fields are not used here), instead of the five keywords below.
    bins : int or (ny, nx) ints, keyword-only
        Number of bins along y and x (an int gives square binning). Default 32.
    extent : ((xmin, xmax), (ymin, ymax)) floats, metres, keyword-only
        Arena covered by the maps. Default: the geometry's ``extent_m`` when there is a geometry, else the
        min and max of the finite positions. Samples outside
        the extent are dropped (with one warning). A sample on the upper edge goes to the last bin.
    sigma : float, bins, keyword-only
        Standard deviation of an optional NaN-aware Gaussian smoothing (see :func:`smooth_maps`).
        Default 0 (no smoothing).
    min_occupancy : int, samples, keyword-only
        Bins with fewer samples are unvisited (NaN). Default 1.
    geometry : Geometry, optional, keyword-only
        The arena's free area (:func:`gridstats.geometry.parse_geometry`): bins whose centre lies outside it
        are NaN (before smoothing, so they never enter a smoothed value), whatever their samples.
    return_occupancy : bool, keyword-only
        Also return the number of samples per bin.

    Returns
    -------
    maps : (U, ny, nx) or (ny, nx) float64 array
        Mean activation per bin, ``maps[u, iy, ix]`` (row = y bin), NaN where unvisited.
    occupancy : (ny, nx) int array, samples
        Only with ``return_occupancy=True``. Per unit, ``(U, ny, nx)``, when some activations are non-finite.

    Notes
    -----
    Samples with a non-finite position are dropped; non-finite activations are left out of their unit's
    mean only. Both are reported by name in one warning. All units are binned in one pass (a sparse one-hot product per chunk of samples; the
    occupancy is one ``bincount``).

    Examples
    --------
    >>> import numpy as np
    >>> pos = np.array([[0.1, 0.1], [0.9, 0.9], [0.9, 0.8]])
    >>> ratemaps(pos, np.array([1.0, 2.0, 4.0]), bins=2, extent=((0, 1), (0, 1)))
    array([[ 1., nan],
           [nan,  3.]])
    """
    pos, act, single = split_samples(positions, activations)
    s = ScoreSettings.from_keywords(settings, bins=bins, extent=extent, sigma=sigma, min_occupancy=min_occupancy,
                                    geometry=geometry)  # fmt: skip
    ny, nx = s.bins
    nonfinite_pos = int((~np.isfinite(pos).all(axis=1)).sum())
    if nonfinite_pos:
        warn(f"positions: {nonfinite_pos} samples with non-finite values were dropped")
    ext = s.extent_of(pos)
    index = bin_index(pos, ext, ny, nx)
    outside = int((index < 0).sum()) - nonfinite_pos
    if outside:
        warn(f"positions: {outside} samples outside the extent {ext} were dropped")
    sums, counts = binned_sums(index, act, ny * nx)
    free = None if s.geometry is None else free_mask(s.geometry, ext, s.bins)
    maps, occupancy = maps_from_sums(sums, counts, (ny, nx), min_occupancy=s.min_occupancy, sigma=s.sigma, act=act,
                                     free=free)  # fmt: skip
    if single:
        maps = maps[0]
        if occupancy.ndim == 3:
            occupancy = occupancy[0]
    return (maps, occupancy) if return_occupancy else maps


def maps_from_sums(sums: FloatArray, counts: NDArray[np.integer], shape: tuple[int, int], *, min_occupancy: int = 1,
                   sigma: float = 0.0, act: NDArray[np.floating] | None = None,
                   free: NDArray[np.bool_] | None = None) -> tuple[FloatArray, NDArray[np.integer]]:  # fmt: skip
    """Rate maps (U, ny, nx) and occupancy from :func:`binned_sums` output (see :func:`ratemaps`).

    ``free`` (ny, nx): the bins of the free area (:func:`gridstats.geometry.free_mask`); the others are NaN.
    """
    ny, nx = shape
    if counts.ndim == 2:
        n_bad = "some" if act is None else int((~np.isfinite(act)).sum())
        warn(f"activations: {n_bad} non-finite values were left out of the means")
    with np.errstate(invalid="ignore", divide="ignore"):
        maps = sums / counts
    maps[np.broadcast_to(counts < int(min_occupancy), maps.shape)] = np.nan
    if free is not None:
        # Before smoothing: a bin outside the free area (a wall, an obstacle) must not lend its rate to others.
        maps[:, ~free.reshape(-1)] = np.nan
    maps = maps.reshape(-1, ny, nx)
    if sigma:
        maps = smooth_maps(maps, sigma=sigma)
    occupancy = counts.reshape(ny, nx) if counts.ndim == 1 else counts.reshape(-1, ny, nx)
    return maps, occupancy
