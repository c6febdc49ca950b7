"""Cubic-spline rotation of square arrays as a precomputed sparse operator.

``scipy.ndimage.rotate(x, angle, reshape=False)`` (order 3, mode "constant", the call DeepMind's scorer
makes) is linear in ``x``: a separable B-spline prefilter followed by a 4 x 4-tap interpolation at the
rotated coordinates. The prefilter is applied to a whole batch of arrays with ``spline_filter1d``; the
interpolation is a sparse matrix with 16 entries per output bin, built here once per (size, angle) and
then applied to all units in one product. Only the output bins that a caller needs are built.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage, sparse, special

from ._validation import FloatArray

__all__ = ["prefilter", "rotation_operator", "rotate90_source"]


def prefilter(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """B-spline coefficients of each (..., M, M) array, as ``ndimage.rotate`` computes them.

    The filter is separable; filtering the last two axes of the whole batch (and not the batch axis)
    gives exactly ``ndimage.spline_filter`` of each array.
    """
    c = ndimage.spline_filter1d(x, 3, axis=-1, mode="constant", output=np.float64)
    return ndimage.spline_filter1d(c, 3, axis=-2, mode="constant", output=np.float64)


def _source_coordinates(M: int, angle: float, out_flat: NDArray[np.integer]) -> tuple[FloatArray, FloatArray]:
    """Input (row, col) that ``ndimage.rotate(..., reshape=False)`` samples for each output bin."""
    c, s = special.cosdg(angle), special.sindg(angle)
    rot = np.array([[c, s], [-s, c]])
    centre = np.array([(M - 1) / 2, (M - 1) / 2])
    offset = centre - rot @ centre
    out = np.stack(np.unravel_index(out_flat, (M, M))).astype(np.float64)
    src = rot @ out + offset[:, None]
    return src[0], src[1]


def _bspline3(t: FloatArray) -> FloatArray:
    t = np.abs(t)
    return np.where(t < 1, 2 / 3 - t * t + t**3 / 2, np.where(t < 2, (2 - t) ** 3 / 6, 0.0))


def _mirror(i: NDArray[np.int64], M: int) -> NDArray[np.int64]:
    # Same extension as the spline prefilter for mode "constant": reflect about the edge sample.
    i = np.abs(i)
    return np.where(i > M - 1, 2 * (M - 1) - i, i)


def rotation_operator(M: int, angle: float, out_flat: NDArray[np.integer]) -> sparse.csr_matrix:
    """Sparse (len(out_flat), M*M) matrix taking spline coefficients to the rotated values.

    Parameters
    ----------
    M : int
        Side of the square array.
    angle : float, degrees
        Counter-clockwise in the (row, col) plane, as ``ndimage.rotate``.
    out_flat : (K,) int array
        Flat indices of the output bins to build.

    Returns
    -------
    op : (K, M*M) scipy.sparse.csr_matrix
        ``op @ prefilter(x).ravel() == ndimage.rotate(x, angle, reshape=False).ravel()[out_flat]``.
    """
    r, q = _source_coordinates(M, angle, out_flat)
    # Outside the input's extent ndimage returns cval (0) rather than extrapolating.
    inside = (r >= 0) & (r <= M - 1) & (q >= 0) & (q <= M - 1)
    fr, fq = np.floor(r).astype(np.int64), np.floor(q).astype(np.int64)
    rows, cols, vals = [], [], []
    k = np.arange(out_flat.size)[inside]
    for a in range(-1, 3):
        for b in range(-1, 3):
            ir, iq = fr[inside] + a, fq[inside] + b
            w = _bspline3(r[inside] - ir) * _bspline3(q[inside] - iq)
            rows.append(k)
            cols.append(_mirror(ir, M) * M + _mirror(iq, M))
            vals.append(w)
    op = sparse.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(out_flat.size, M * M)
    )
    op.sum_duplicates()
    return op


def rotate90_source(M: int, out_flat: NDArray[np.integer]) -> NDArray[np.intp]:
    """Flat input index that a 90-degree ``ndimage.rotate`` reads for each output bin.

    A quarter turn maps the grid onto itself, so the rotation is an exact permutation:
    ``rotate(x, 90)[r, q] == x[q, M - 1 - r]``.
    """
    r, q = np.unravel_index(out_flat, (M, M))
    return q * M + (M - 1 - r)
