"""Skaggs spatial information."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ._validation import FloatArray, GridstatsInputError, as_float_array, check_maps
from .fields import nonnegative

__all__ = ["spatial_information"]


def spatial_information(ratemaps: ArrayLike, occupancy: ArrayLike) -> FloatArray:
    """Skaggs spatial information of each map, in bits per unit activation.

    Parameters
    ----------
    ratemaps : (..., ny, nx) float array
        Mean activation per bin, NaN where unvisited (made non-negative with
        :func:`gridstats.fields.nonnegative`).
    occupancy : (ny, nx) or (..., ny, nx) float array, samples or seconds
        Time spent in each bin (any unit: only its proportions matter).

    Returns
    -------
    info : (...) float64 array, bits per unit activation
        ``I = Σ_i p_i (λ_i / λ̄) log2(λ_i / λ̄)`` over visited bins, with ``p_i`` the occupancy
        probability, ``λ̄ = Σ_i p_i λ_i`` and ``0 log 0 = 0``. NaN when ``λ̄`` is 0. Unlike BNT/opexebo,
        the log term is not clamped, so bins below the mean rate count (negatively).

    References
    ----------
    Skaggs, McNaughton, Gothard & Markus (1993) An information-theoretic approach to deciphering the
    hippocampal code. NIPS 5, 1030-1037.

    Examples
    --------
    >>> import numpy as np
    >>> spatial_information(np.array([[1.0, 0.0], [1.0, 0.0]]), np.ones((2, 2)))
    array(1.)
    """
    lam = nonnegative(check_maps(ratemaps))
    occ = as_float_array(occupancy, name="occupancy", min_ndim=2).astype(np.float64)
    try:
        occ = np.broadcast_to(occ, lam.shape)
    except ValueError:
        raise GridstatsInputError(
            f"expected occupancy of shape {lam.shape[-2:]} or {lam.shape}, got {occ.shape}"
        ) from None
    if (occ < 0).any() or not np.isfinite(occ).all():
        raise GridstatsInputError("expected occupancy >= 0 and finite in every bin, got negative or non-finite values")
    use = np.isfinite(lam) & (occ > 0)
    p = np.where(use, occ, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = p / p.sum(axis=(-2, -1), keepdims=True)
        lam0 = np.where(use, lam, 0.0)
        mean = (p * lam0).sum(axis=(-2, -1), keepdims=True)
        ratio = lam0 / mean
        term = np.where(ratio > 0, p * ratio * np.log2(np.where(ratio > 0, ratio, 1.0)), 0.0)
        info = term.sum(axis=(-2, -1))
    return np.where(mean[..., 0, 0] > 0, info, np.nan)
