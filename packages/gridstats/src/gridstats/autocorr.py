"""Spatial autocorrelograms (SACs): Pearson correlation of a map with each shifted copy of itself.

All units are done at once with batched real FFTs: each of the six sums in the Pearson formula for
every shift is a cross-correlation of the map, its square or its visited-bin mask.
"""

from __future__ import annotations

import numpy as np
import scipy.fft as sfft
from numpy.typing import ArrayLike, NDArray

from ._validation import FloatArray, GridstatsInputError, check_maps, warn

__all__ = ["autocorrelograms"]



def batch_size(M: int) -> int:
    """Maps per batch for (M, M) arrays: about 1 MB of float64 per temporary.

    Measured on the 2-core reference machine: at 32 x 32 maps, batches of ~32 run 3-10 times faster than
    batches of 256, because the dozen temporaries of a batch then stay in cache.
    """
    return int(max(4, min(64, 150_000 // (M * M))))


# An overlap whose variance is below this fraction of the map's variance counts as constant. The FFT sums
# carry rounding errors ~1e-13 of the map's total power, so a smaller bound would turn noise into +-1.
_VAR_TOL = 1e-8
# In nan_mode="zero", a map with an overlap whose variance is below this fraction of the map's variance
# is recomputed with direct sums of the raw values (as DeepMind's convolve2d does): there the FFT sums of
# the centred map have too few significant digits to give DeepMind's numbers (they give +-1 on the
# exponentially small tails of a place field, and so does an exact computation).
_DIRECT_TOL = 1e-4


def _direct_xcorr(a: FloatArray, b: FloatArray) -> FloatArray:
    """sum_x a(x) b(x + s) for every shift s by direct sums (no FFT), for (B, ny, nx) batches.

    For each row shift dy, G[x, x'] = sum_y a[y, x] b[y + dy, x'] is one batched matrix product; the
    column shift dx = x' - x sums a diagonal of G (G is scattered so that each diagonal is a column, then
    summed). Each value is then a plain sum over its overlap, as in ``scipy.signal.convolve2d``.
    """
    B, ny, nx = a.shape
    x, xp = np.divmod(np.arange(nx * nx), nx)
    col = xp - x + nx - 1
    out = np.empty((B, 2 * ny - 1, 2 * nx - 1))
    H = np.zeros((B, nx, 2 * nx - 1))
    for dy in range(-(ny - 1), ny):
        ya = slice(max(0, -dy), ny - max(0, dy))
        yb = slice(max(0, dy), ny + min(0, dy))
        G = np.matmul(a[:, ya].transpose(0, 2, 1), b[:, yb])
        H[:, x, col] = G.reshape(B, nx * nx)
        out[:, dy + ny - 1] = H.sum(axis=1)
    return out


def deepmind_sac(maps: ArrayLike) -> FloatArray:
    """DeepMind's ``calculate_sac`` (NaN read as 0) with direct sums, for a (B, ny, nx) batch.

    The formula is DeepMind's, on the raw (uncentred) values: ``r = (Σab/n − ΣaΣb/n²) / (σ_a σ_b)``,
    with ``σ² = Σa²/n − (Σa/n)²``; a shift where DeepMind's arithmetic gives NaN or ±inf is 0.
    """
    f = np.nan_to_num(np.asarray(maps, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0)
    B, ny, nx = f.shape
    ones = np.ones_like(f)
    s = _direct_xcorr(np.concatenate([f, f, f * f]), np.concatenate([f, ones, ones]))
    s12, s1, s11 = s[:B], s[B : 2 * B], s[2 * B :]
    s2, s22 = _flip(s1), _flip(s11)  # sum 1(x) g(x + s) = sum g(y) 1(y - s)
    d_y = np.arange(-(ny - 1), ny)
    d_x = np.arange(-(nx - 1), nx)
    n = ((ny - np.abs(d_y))[:, None] * (nx - np.abs(d_x))[None, :]).astype(np.float64)[None]
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        sd1 = np.sqrt(s11 / n - (s1 / n) ** 2)
        sd2 = np.sqrt(s22 / n - (s2 / n) ** 2)
        r = (s12 / n - s1 * s2 / (n * n)) / (sd1 * sd2)
    return np.where(np.isfinite(r), r, 0.0)


def _fft(x: FloatArray, P: tuple[int, int], workers: int) -> NDArray[np.complex128]:
    """Zero-padded 2-D real FFT, one axis at a time so the all-zero padding rows are never transformed."""
    a = sfft.rfft(x, n=P[1], axis=-1, workers=workers)
    return sfft.fft(a, n=P[0], axis=-2, workers=workers, overwrite_x=True)


def _xcorr(fa: NDArray[np.complex128], fb: NDArray[np.complex128], shape: tuple[int, int], P: tuple[int, int],
           workers: int) -> FloatArray:  # fmt: skip
    """sum_x a(x) b(x + s) for every shift s, from the spectra of a and b, cropped to the (2ny-1, 2nx-1) grid."""
    ny, nx = shape
    c = sfft.irfft2(np.conj(fa) * fb, s=P, axes=(-2, -1), workers=workers)
    # Shifts -(n-1)..(n-1) sit at the two ends of the circular result; move them into one centred block.
    out = np.empty(c.shape[:-2] + (2 * ny - 1, 2 * nx - 1))
    out[..., : ny - 1, : nx - 1] = c[..., P[0] - (ny - 1) :, P[1] - (nx - 1) :]
    out[..., : ny - 1, nx - 1 :] = c[..., P[0] - (ny - 1) :, :nx]
    out[..., ny - 1 :, : nx - 1] = c[..., :ny, P[1] - (nx - 1) :]
    out[..., ny - 1 :, nx - 1 :] = c[..., :ny, :nx]
    return out


def _box_sums(f: FloatArray, ny: int, nx: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Pair counts and sums of f and f^2 over the overlap O(s) = {x : x and x + s inside} of every shift s.

    Along each axis of length L, the window for shift d is [max(0, -d), L - max(0, d)): for d <= 0 that is
    the total minus a prefix sum, for d > 0 a prefix sum. f and f^2 go through together.
    """
    B = f.shape[0]
    g = np.concatenate([f, f * f])
    rows = np.zeros((2 * B, ny + 1, nx))
    np.cumsum(g, axis=1, out=rows[:, 1:])
    w = np.empty((2 * B, 2 * ny - 1, nx))
    np.subtract(rows[:, ny : ny + 1], rows[:, ny - 1 :: -1], out=w[:, :ny])
    w[:, ny:] = rows[:, ny - 1 : 0 : -1]
    cols = np.zeros((2 * B, 2 * ny - 1, nx + 1))
    np.cumsum(w, axis=2, out=cols[..., 1:])
    out = np.empty((2 * B, 2 * ny - 1, 2 * nx - 1))
    np.subtract(cols[..., nx : nx + 1], cols[..., nx - 1 :: -1], out=out[..., :nx])
    out[..., nx:] = cols[..., nx - 1 : 0 : -1]
    d_y = np.arange(-(ny - 1), ny)
    d_x = np.arange(-(nx - 1), nx)
    n = ((ny - np.abs(d_y))[:, None] * (nx - np.abs(d_x))[None, :]).astype(np.float64)[None]
    return n, out[:B], out[B:]


def _flip(x: FloatArray) -> FloatArray:
    """Value at shift -s for every shift s (the centred grid is symmetric about its middle)."""
    return x[..., ::-1, ::-1]


def sac_batch(maps: FloatArray, valid: NDArray[np.bool_], *, min_overlap: int = 2, nan_mode: str = "exclude",
              workers: int = 1) -> FloatArray:  # fmt: skip
    """SACs of a (B, ny, nx) batch with validity mask ``valid``; see :func:`autocorrelograms`."""
    if nan_mode == "zero":
        raw = maps
        maps = np.where(valid, maps, 0.0)
        valid = np.ones_like(valid)
    shared_mask = bool((valid == valid[:1]).all())
    B, ny, nx = maps.shape
    P = (sfft.next_fast_len(2 * ny - 1, real=True), sfft.next_fast_len(2 * nx - 1, real=True))
    v = valid.astype(np.float64)
    nvalid = v.sum(axis=(-2, -1))
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(valid, maps, 0.0).sum(axis=(-2, -1)) / nvalid
        f = np.where(valid, maps - mean[:, None, None], 0.0)
        sd = np.sqrt((f * f).sum(axis=(-2, -1)) / nvalid)
        # Scale each map to unit variance so that one absolute tolerance fits every map.
        f = f / np.where(sd > 0, sd, 1.0)[:, None, None]
    f1 = _fft(f, P, workers)
    s12 = _xcorr(f1, f1, (ny, nx), P, workers)
    if shared_mask and valid[0].all():
        # Fully visited maps: the overlaps are rectangles, so the sums of f and f^2 over them are box
        # sums of integral images, and the pair counts are known (two FFTs saved per map).
        n, s1, s11 = _box_sums(f, ny, nx)
    else:
        fv = _fft(v[:1] if shared_mask else v, P, workers)
        f2 = _fft(f * f, P, workers)
        n = np.rint(_xcorr(fv, fv, (ny, nx), P, workers))
        s1 = _xcorr(f1, fv, (ny, nx), P, workers)  # sum f(x) v(x+s)
        s11 = _xcorr(f2, fv, (ny, nx), P, workers)
    # r(-s) = r(s) exactly in theory, so compute the shifts with dy <= 0 (the first ny rows) and mirror them:
    # half the arithmetic, and an output that is point-symmetric to the last bit.
    M_y, M_x = 2 * ny - 1, 2 * nx - 1
    va = np.multiply(n, s11, out=s11)
    va -= s1 * s1
    top = slice(0, ny)
    n_t = n[:, top]
    s2_t = _flip(s1)[:, top]  # sum v(x) f(x+s) = sum f(y) v(y-s)
    vb_t = _flip(va)[:, top]  # n is point-symmetric, so vb = flip(va)
    va_t = va[:, top]
    cov = s12[:, top]
    cov *= n_t
    cov -= s1[:, top] * s2_t
    # Too small an overlap is folded into the variance test with an infinite bar.
    bar = n_t * n_t * _VAR_TOL
    bar[n_t < min_overlap] = np.inf
    bad = (va_t <= bar) | (vb_t <= bar)
    if nan_mode == "zero":
        tiny = n_t * n_t * _DIRECT_TOL
        direct = (((va_t <= tiny) | (vb_t <= tiny)) & (n_t >= 2)).any(axis=(-2, -1)) & (sd > 0)
    den = va_t * vb_t
    with np.errstate(invalid="ignore", divide="ignore"):
        np.sqrt(den, out=den)
        np.divide(cov, den, out=cov)
    np.copyto(cov, np.nan, where=bad)
    # Rounding can push |r| a hair past 1 on perfectly correlated overlaps.
    np.clip(cov, -1.0, 1.0, out=cov)
    r = np.empty((B, M_y, M_x))
    r[:, :ny] = cov
    r[:, ny:] = cov[:, ny - 2 :: -1, ::-1]
    r[:, ny - 1, nx:] = cov[:, ny - 1, nx - 2 :: -1]
    r[~(sd > 0)] = np.nan
    if nan_mode == "zero":
        r[np.isnan(r) & (sd > 0)[:, None, None]] = 0.0
        if direct.any():
            r[direct] = deepmind_sac(raw[direct])
    return r


def autocorrelograms(ratemaps: ArrayLike, *, nan_mode: str = "exclude", min_overlap: int = 2) -> FloatArray:
    """Spatial autocorrelogram of each map.

    Parameters
    ----------
    ratemaps : (..., ny, nx) float array
        Maps with NaN at unvisited bins; leading axes (units, ...) are kept.
    nan_mode : {"exclude", "zero"}, keyword-only
        ``"exclude"`` (default): unvisited bins are left out of every overlap, so each value is the
        Pearson correlation over the pairs of bins that are both visited. ``"zero"``: DeepMind's
        ``calculate_sac`` (``scores.py``, Banino et al. 2018): NaN bins are read as visited bins of value 0
        and undefined shifts are 0; maps with an ill-conditioned overlap (variance below 1e-4 of the map's,
        e.g. the tails of a noise-free place field) are recomputed with direct sums as DeepMind does, so
        the result matches it to ~1e-9 there too.
    min_overlap : int, bins, keyword-only
        Shifts with fewer overlapping visited bin pairs are undefined. Default 2, the least a
        correlation needs.

    Returns
    -------
    sac : (..., 2 ny - 1, 2 nx - 1) float64 array
        ``sac[..., ny - 1 + dy, nx - 1 + dx]`` is the correlation of ``map[y, x]`` with
        ``map[y + dy, x + dx]`` (shift in bins, row = y). The centre is 1. The SAC is point-symmetric.
        Undefined shifts (too small an overlap, or a constant overlap) are NaN with ``"exclude"`` and 0
        with ``"zero"``. Empty, constant or all-NaN maps give an all-NaN SAC (one warning).

    Notes
    -----
    For a shift s with overlap O(s) of n visited pairs,
    ``r(s) = (n Σ ab − Σ a Σ b) / sqrt((n Σ a² − (Σ a)²)(n Σ b² − (Σ b)²))`` with ``a = f(x)``,
    ``b = f(x + s)``, ``x ∈ O(s)``. The six sums are computed for all shifts by FFT cross-correlation of
    the map, its square and its mask. With ``"exclude"``, an overlap whose variance is below 1e-8 of the
    map's variance counts as constant (NaN): the FFT rounding would otherwise turn it into +-1. An exact
    computation, DeepMind's included, gives +-1-like values there, so on noise-free place fields
    ``"exclude"`` differs from DeepMind at the outer shifts (and in score_90: 0.31 against 0.76 on a
    32-bin field of sigma 3 bins); ``"zero"`` matches DeepMind.

    Examples
    --------
    >>> import numpy as np
    >>> m = np.array([[0.0, 1.0], [2.0, 4.0]])
    >>> sac = autocorrelograms(m)
    >>> sac.shape, float(sac[1, 1])
    ((3, 3), 1.0)
    """
    if nan_mode not in ("exclude", "zero"):
        raise GridstatsInputError(f"expected nan_mode 'exclude' or 'zero', got {nan_mode!r}")
    if int(min_overlap) < 2:
        raise GridstatsInputError(f"expected min_overlap >= 2 bins, got {min_overlap!r}")
    maps = check_maps(ratemaps)
    lead, (ny, nx) = maps.shape[:-2], maps.shape[-2:]
    flat = maps.reshape(-1, ny, nx)
    out = np.empty((flat.shape[0], 2 * ny - 1, 2 * nx - 1))
    step = batch_size(2 * max(ny, nx) - 1)
    for start in range(0, flat.shape[0], step):
        b = flat[start : start + step]
        out[start : start + step] = sac_batch(
            b, np.isfinite(b), min_overlap=int(min_overlap), nan_mode=nan_mode, workers=-1
        )
    degenerate = np.isnan(out[:, ny - 1, nx - 1])
    if degenerate.any():
        warn(f"{int(degenerate.sum())} of {flat.shape[0]} maps are empty, constant or all-NaN: their SAC is NaN")
    return out.reshape(*lead, 2 * ny - 1, 2 * nx - 1)
