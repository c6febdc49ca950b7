"""Hexagonality: the angular Fourier power of an autocorrelogram's ring at orders 2, 4 and 6, batched over units.

Gridness says whether a SAC has six-fold symmetry; it does not say what a non-hexagonal map is. The angular
spectrum does: on each circle about the SAC's centre, a hexagonal lattice has power at orders 6, 12, ... only;
a square lattice at 4, 8, ...; stripes (one plane wave) at every even order, 2 included. Blends of the three
split their power between the orders in proportion.

The SAC is sampled on circles of the gridness annulus (bilinear interpolation, a sparse operator built once
per map size) at about 2 pi n equally spaced angles (:func:`n_angles`), so the orders are exactly orthogonal;
one real FFT per circle gives every order of every unit at once.
"""

from __future__ import annotations

import functools

import numpy as np
import scipy.fft as sfft
from numpy.typing import ArrayLike
from scipy import sparse

from ._validation import FloatArray, GridstatsInputError, check_maps

__all__ = ["hexagonality", "HEX_ORDERS", "n_angles", "CIRCLE_STEP"]

HEX_ORDERS = (2, 4, 6)
_MAX_ORDER = 8


def n_angles(n: int) -> int:
    """Angles per circle for maps of side n: about one sample per bin along the outermost circle (radius n).

    Orders 1..8 need far fewer; at this density the interpolation's kinks alias into them by < 1e-3 (the
    brute-force test at 720 angles); a multiple of 12, so that the samples are as symmetric as the square and
    hexagonal lattices.
    """
    return int(12 * np.ceil(np.pi * n / 6))


# Circles every half bin from the inner radius outwards: finer than the bilinear interpolation resolves.
CIRCLE_STEP = 0.5
# A ring whose angular variance is below this (SAC units squared) is flat: its orders are undefined (NaN).
_FLAT = 1e-12


def circle_radii(n: int, inner_radius: float) -> FloatArray:
    """Radii in bins of the circles sampled in maps of side n: ``inner * n + CIRCLE_STEP * (j + 1/2)`` up to n."""
    r0 = float(inner_radius) * n
    count = max(0, int(np.floor((n - r0) / CIRCLE_STEP - 0.5)) + 1)
    return r0 + CIRCLE_STEP * (np.arange(count, dtype=np.float64) + 0.5)


@functools.lru_cache(maxsize=16)
def _polar_operator(n: int, inner_radius: float) -> tuple[sparse.csr_matrix, FloatArray]:
    """Sparse (C * A, M * M) bilinear sampling of a (M, M) SAC on C circles, and their radii (C,)."""
    M = 2 * n - 1
    radii = circle_radii(n, inner_radius)
    A = n_angles(n)
    theta = 2 * np.pi * np.arange(A) / A
    # Row = y (dy), column = x (dx), angle counter-clockwise from +x; the centre is bin (n-1, n-1).
    y = (n - 1) + radii[:, None] * np.sin(theta)[None, :]
    x = (n - 1) + radii[:, None] * np.cos(theta)[None, :]
    y, x = y.ravel(), x.ravel()
    y0, x0 = np.floor(y).astype(np.int64), np.floor(x).astype(np.int64)
    fy, fx = y - y0, x - x0
    rows, cols, vals = [], [], []
    k = np.arange(y.size)
    for dy, wy in ((0, 1 - fy), (1, fy)):
        for dx, wx in ((0, 1 - fx), (1, fx)):
            iy, ix = y0 + dy, x0 + dx
            # Beyond the SAC's edge (the outermost circles reach it) reads 0, as rotations do there.
            ok = (iy >= 0) & (iy < M) & (ix >= 0) & (ix < M)
            rows.append(k[ok])
            cols.append(iy[ok] * M + ix[ok])
            vals.append((wy * wx)[ok])
    op = sparse.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                           shape=(y.size, M * M))  # fmt: skip
    op.sum_duplicates()
    return op, radii


def circle_spectra(sac: FloatArray, n: int, inner_radius: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Per-circle angular power of a (B, M, M) batch: ``(power (B, C, 8) orders 1..8, variance (B, C), radii (C,))``.

    ``power[:, j, m - 1]`` is ``2 |c_m|^2`` of circle j, with ``c_m`` its m-th angular Fourier coefficient, and
    ``variance[:, j]`` the circle's angular variance (the sum of ``2 |c_m|^2`` over every order m >= 1, Parseval).
    """
    op, radii = _polar_operator(n, float(inner_radius))
    B = sac.shape[0]
    A = n_angles(n)
    vals = op @ np.ascontiguousarray(np.nan_to_num(sac, nan=0.0).reshape(B, -1).T)  # (C * A, B)
    # Angles last (contiguous) for the FFT.
    f = sfft.rfft(np.ascontiguousarray(vals.T).reshape(B, radii.size, A), axis=-1)
    p = (f.real**2 + f.imag**2) / (A * A)
    var = 2.0 * p[..., 1:].sum(axis=-1) - p[..., -1]  # A is even: the Nyquist order counts once
    return 2.0 * p[..., 1 : _MAX_ORDER + 1], var, radii


def hexagonality(sac: ArrayLike, *, inner_radius: float = 0.2, outer_radius: ArrayLike = 1.0) -> dict[str, FloatArray]:
    """Angular Fourier power of each SAC's ring at orders 2, 4 and 6, and the six-fold share.

    Parameters
    ----------
    sac : (..., M, M) float array
        Autocorrelograms of (n, n) maps, ``M = 2 n - 1`` (:func:`gridstats.autocorrelograms`, with the
        ``nan_mode`` of the gridness). NaN (undefined shifts) is read as 0, as :func:`ring_correlations`
        does; the rate maps' unvisited bins are the SAC's business (its ``nan_mode``).
    inner_radius : float, fraction of n, keyword-only
        Inner radius of the ring, as gridness's annuli (bins at distance <= ``inner_radius * n`` are out,
        which removes the central peak). Default 0.2.
    outer_radius : float or (...) float array, fraction of n, keyword-only
        Outer radius of the ring, per unit or for all. Default 1.0 (the largest gridness annulus).
        :func:`gridstats.score` passes each unit's ``mask_60``, the annulus that its gridness chose. NaN
        gives NaN.

    Returns
    -------
    scores : dict of (...) float64 arrays
        ``p2``, ``p4``, ``p6``: the fraction of the ring's angular variance at order 2, 4, 6 (each in [0, 1];
        the fractions of all orders m >= 1 sum to 1); ``share`` = ``p6 / (p2 + p4 + p6)``; and ``power``,
        shape (..., 8), the fractions at orders 1 to 8. A flat ring (an all-NaN or constant map, or a ring
        beyond the SAC) gives NaN.

    Notes
    -----
    The SAC is sampled by bilinear interpolation at ``n_angles(n)`` (about 2 pi n) equal angles on circles of radius
    ``inner_radius * n + 0.5 (j + 1/2)`` bins up to ``outer_radius * n``. With ``c_m(r)`` the m-th angular
    Fourier coefficient of circle r and ``v(r)`` its angular variance, ``p_m = Σ_r r 2|c_m(r)|² / Σ_r r v(r)``:
    each circle weighs as its length, so the ring is weighted by area as in the gridness annuli, and the
    circle means (order 0, the radial profile) drop out.

    Why ``p6 / (p2 + p4 + p6)``: a SAC is point-symmetric, so every odd order is 0 (up to interpolation
    error); orders 2, 4 and 6 are the lowest orders of stripes, a square lattice and a hexagonal lattice.
    Order 8 is left out because no lattice has it as its lowest order (it is the square lattice's second
    harmonic), and summing it would let squares lower the share of hexagons' rivals. Three plane waves at
    60 degrees have power only at orders 0, 6, 12, ... (share 1); two at 90 degrees only at 0, 4, 8, ...
    (share 0, all of ``p2 + p4 + p6`` at order 4); one plane wave at every even order (``p2`` large).

    Examples
    --------
    >>> import numpy as np
    >>> y, x = np.mgrid[0:32, 0:32] * 2 * np.pi / 8
    >>> hexmap = sum(np.cos(np.cos(a) * x + np.sin(a) * y) for a in np.radians([30, 90, 150]))
    >>> from gridstats import autocorrelograms
    >>> round(float(hexagonality(autocorrelograms(hexmap))["share"]), 2)
    0.98
    """
    s = check_maps(sac, name="sac")
    M = s.shape[-1]
    if s.shape[-2] != M or M % 2 == 0:
        raise GridstatsInputError(f"expected square SACs of odd side 2n-1, got shape {s.shape}")
    if not 0 <= float(inner_radius) < 1:
        raise GridstatsInputError(f"expected 0 <= inner_radius < 1 (fraction of n), got {inner_radius!r}")
    lead = s.shape[:-2]
    try:
        outer = np.broadcast_to(np.asarray(outer_radius, dtype=np.float64), lead).reshape(-1)
    except ValueError:
        raise GridstatsInputError(f"expected outer_radius a number or of shape {lead}, got shape "
                                  f"{np.shape(outer_radius)}") from None  # fmt: skip
    n = (M + 1) // 2
    flat = s.reshape(-1, M, M)
    out = np.empty((flat.shape[0], _MAX_ORDER))
    step = 64
    for start in range(0, flat.shape[0], step):
        sl = slice(start, start + step)
        out[sl] = ring_power(flat[sl], n, float(inner_radius), outer[sl])
    res = {f"p{m}": out[:, m - 1].reshape(lead) for m in HEX_ORDERS}
    with np.errstate(invalid="ignore", divide="ignore"):
        res["share"] = (res["p6"] / (res["p2"] + res["p4"] + res["p6"])).reshape(lead)
    res["power"] = out.reshape(*lead, _MAX_ORDER)
    return res


def ring_power(sac: FloatArray, n: int, inner_radius: float, outer: FloatArray) -> FloatArray:
    """(B, 8) fractions of ring variance at orders 1..8 of a (B, M, M) batch; ``outer`` (B,) in units of n."""
    power, var, radii = circle_spectra(sac, n, inner_radius)
    with np.errstate(invalid="ignore"):
        w = radii[None, :] * (radii[None, :] <= outer[:, None] * n)  # (B, C); NaN outer: no circle
    den = (w * var).sum(axis=1)
    num = np.einsum("bc,bcm->bm", w, power)
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = num / den[:, None]
    frac[~(den > _FLAT * np.maximum(w.sum(axis=1), 1.0))] = np.nan
    return frac
