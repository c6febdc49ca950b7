"""Samples to bins: the private helpers that ``ratemaps``, ``score``, ``shuffle_thresholds`` and the SAC peak
search share.

Samples arrive as positions ``(..., 2)`` and activations ``(..., U)`` with the same leading shape; they are
flattened to ``(T, 2)`` and ``(T, U)`` and each sample gets the flat index ``iy * nx + ix`` of its spatial bin.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import Extent, GridstatsInputError, as_float_array, check_extent

__all__ = ["split_samples", "default_extent", "bin_index", "bin_size"]


def split_samples(positions: ArrayLike, activations: ArrayLike) -> tuple[NDArray[np.floating], NDArray[np.floating], bool]:
    """Flatten to (T, 2) positions and (T, U) activations; return whether the input had no unit axis."""
    pos = as_float_array(positions, name="positions")
    act = as_float_array(activations, name="activations")
    if pos.shape[-1] != 2:
        raise GridstatsInputError(f"expected positions of shape (..., 2), got shape {pos.shape}")
    lead = pos.shape[:-1]
    if act.shape == lead:
        single = True
        act = act.reshape(-1, 1)
    elif act.shape[:-1] == lead:
        single = False
        act = act.reshape(-1, act.shape[-1])
    else:
        raise GridstatsInputError(
            f"expected activations of shape {lead} + (units,) to match positions {pos.shape}, got {act.shape}"
        )
    return pos.reshape(-1, 2), act, single


def default_extent(positions: ArrayLike) -> Extent:
    """Extent spanned by the finite positions: ``((xmin, xmax), (ymin, ymax))`` in metres.

    Parameters
    ----------
    positions : (..., 2) float array, metres

    Returns
    -------
    extent : ((xmin, xmax), (ymin, ymax)) floats, metres
        The min and max of the finite positions; an axis with no spread is widened by 0.5 m each side.
    """
    pos = as_float_array(positions, name="positions").reshape(-1, 2)
    finite = np.isfinite(pos).all(axis=1)
    if not finite.any():
        raise GridstatsInputError("expected finite positions, got none; check the positions array")
    lo = pos[finite].min(axis=0).astype(np.float64)
    hi = pos[finite].max(axis=0).astype(np.float64)
    flat = hi <= lo
    lo[flat] -= 0.5
    hi[flat] += 0.5
    return (float(lo[0]), float(hi[0])), (float(lo[1]), float(hi[1]))


def bin_index(pos: NDArray[np.floating], extent: Extent, ny: int, nx: int) -> NDArray[np.int64]:
    """Flat bin index iy * nx + ix per sample of (T, 2) ``pos``, -1 for samples outside the extent or non-finite."""
    (x0, x1), (y0, y1) = extent
    fx = (pos[:, 0] - x0) * (nx / (x1 - x0))
    fy = (pos[:, 1] - y0) * (ny / (y1 - y0))
    with np.errstate(invalid="ignore"):
        ok = (fx >= 0) & (fx <= nx) & (fy >= 0) & (fy <= ny)
    # A sample exactly on the upper edge belongs to the last bin, as in numpy.histogram.
    ix = np.minimum(np.where(ok, fx, 0).astype(np.int64), nx - 1)
    iy = np.minimum(np.where(ok, fy, 0).astype(np.int64), ny - 1)
    return np.where(ok, iy * nx + ix, -1)


def bin_size(extent: ArrayLike | None, n_bins: tuple[int, int]) -> tuple[float, float]:
    """(width, height) of one bin in metres of ``n_bins = (ny, nx)`` bins over ``extent``; (NaN, NaN) without it."""
    if extent is None:
        return np.nan, np.nan
    (x0, x1), (y0, y1) = check_extent(extent)
    ny, nx = n_bins
    return (x1 - x0) / nx, (y1 - y0) / ny
