"""Gridness (60 and 90 degree), grid spacing and orientation, batched over units.

The scores follow DeepMind's ``scores.py`` (Banino et al. 2018): the SAC is rotated by 30, 45, 60, 90, 120,
135 and 150 degrees with ``scipy.ndimage.rotate`` (cubic spline), correlated with itself inside ten annuli
(inner radius 0.2 n, outer radius 0.4 n ... 1.0 n bins) and each score is the best annulus. Two exact
identities make this cheap: a quarter turn is a permutation of the grid, so the 90/120/135/150 degree
rotations come from the 0/30/45/60 degree ones; and a SAC is point-symmetric, as is its rotation, so only
half of each annulus is interpolated.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import sparse

from ._binning import bin_size
from ._rotation import prefilter, rotation_operator
from ._validation import FloatArray, GridstatsInputError, check_maps, warn
from .autocorr import batch_size, sac_batch
from .hexagonality import HEX_ORDERS, ring_power
from .peaks import PEAK_NAMES, peaks_batch

__all__ = ["grid_scores", "ring_correlations", "ANGLES"]

ANGLES = (30, 45, 60, 90, 120, 135, 150)
_INTERPOLATED = (30, 45, 60)
# DeepMind adds this to the ring variance so that flat rings do not divide by zero.
_DM_EPS = 1e-5


# (half-annulus bins, their quarter-turn sources, annulus membership (n_annuli, bins), the stacked 30/45/60
# degree rotation operator, annulus areas): what the rotations of one map size need, built once.
_Geometry = tuple[NDArray[np.intp], NDArray[np.intp], FloatArray, Any, FloatArray]


@functools.lru_cache(maxsize=16)
def _geometry(n: int, inner: float, outer: tuple[float, ...]) -> _Geometry:
    M = 2 * n - 1
    off = np.arange(M) - (n - 1)
    dy, dx = np.meshgrid(off, off, indexing="ij")
    d = np.hypot(dy, dx).ravel()
    # As DeepMind's circle_mask: a bin belongs to a disc of radius R when its distance to the centre <= R.
    ring = (d <= max(outer) * n) & ~(d <= inner * n)
    upper = ((dy > 0) | ((dy == 0) & (dx > 0))).ravel()
    half = np.flatnonzero(ring & upper)
    K = np.stack([(d[half] <= o * n) for o in outer]).astype(np.float64)
    # rotate90_source gives where a quarter turn reads from; we need the bin that lands on `half`.
    r, q = np.unravel_index(half, (M, M))
    inv90 = (M - 1 - q) * M + r
    op = rotation_operator(M, _INTERPOLATED[0], half)
    ops = [op] + [rotation_operator(M, a, half) for a in _INTERPOLATED[1:]]
    A = sparse.vstack(ops).tocsr()
    # An annulus without bins (maps of 2 x 2 bins) gives NaN through a NaN area, not an error.
    area = np.where(K.sum(axis=1) > 0, K.sum(axis=1), np.nan)
    return half, inv90, K, A, area


def ring_correlations(sac: ArrayLike, *, inner_radius: float = 0.2, outer_radii: Sequence[float] | None = None,
                      correlation: str = "deepmind") -> FloatArray:  # fmt: skip
    """Correlation of each SAC with its rotations inside each annulus.

    Parameters
    ----------
    sac : (..., M, M) float array
        Point-symmetric autocorrelograms, ``M = 2 n - 1``; NaN is read as 0 (as DeepMind does).
    inner_radius : float, fraction of n, keyword-only
        Bins at distance <= ``inner_radius * n`` from the centre are outside every annulus. Default 0.2.
    outer_radii : sequence of floats, fraction of n, keyword-only
        Outer radius of each annulus (a bin at distance <= radius is in). Default ``linspace(0.4, 1, 10)``.
    correlation : {"deepmind", "pearson"}, keyword-only
        ``"deepmind"``: covariance with the rotated SAC about the unrotated ring mean, divided by the
        unrotated ring variance + 1e-5 (``scores.py``). ``"pearson"``: the Pearson correlation over the ring.

    Returns
    -------
    corr : (..., n_annuli, 7) float64 array
        Column j is the rotation by ``ANGLES[j]`` = 30, 45, 60, 90, 120, 135, 150 degrees.
    """
    if correlation not in ("deepmind", "pearson"):
        raise GridstatsInputError(f"expected correlation 'deepmind' or 'pearson', got {correlation!r}")
    s = check_maps(sac, name="sac")
    M = s.shape[-1]
    if s.shape[-2] != M or M % 2 == 0:
        raise GridstatsInputError(f"expected square SACs of odd side 2n-1, got shape {s.shape}")
    n = (M + 1) // 2
    inner_radius, outer = _check_radii(inner_radius, outer_radii)
    geom = _geometry(n, float(inner_radius), outer)
    lead = s.shape[:-2]
    flat = s.reshape(-1, M, M)
    out = np.empty((flat.shape[0], len(outer), len(ANGLES)))
    step = batch_size(M)
    for start in range(0, flat.shape[0], step):
        out[start : start + step] = _ring_batch(flat[start : start + step], geom, correlation)
    return out.reshape(*lead, len(outer), len(ANGLES))


def _check_radii(inner_radius: float, outer_radii: Sequence[float] | None) -> tuple[float, tuple[float, ...]]:
    outer = tuple(float(o) for o in (np.linspace(0.4, 1.0, 10) if outer_radii is None else outer_radii))
    if not outer or min(outer) <= inner_radius or inner_radius < 0:
        raise GridstatsInputError(
            f"expected 0 <= inner_radius < every outer radius, got inner={inner_radius}, outer={outer}"
        )
    return float(inner_radius), outer


def _ring_batch(b: FloatArray, geom: _Geometry, correlation: str, symmetric: bool = False) -> FloatArray:
    """(B, n_annuli, 7) ring correlations of a (B, M, M) batch of SACs (``symmetric``: exactly point-symmetric)."""
    half, inv90, K, A, area = geom
    h = half.size
    b = np.nan_to_num(b, nan=0.0)
    if not symmetric:
        # Symmetrise so that the half-annulus sums equal half of the full ones exactly.
        b = 0.5 * (b + b[:, ::-1, ::-1])
    coef = prefilter(b).reshape(b.shape[0], -1)
    # Units last everywhere below: the sparse product and the gathers then read contiguous rows.
    rot = A @ np.ascontiguousarray(coef.T)  # (3h, B)
    bT = np.ascontiguousarray(b.reshape(b.shape[0], -1).T)
    sT = bT[half]
    gT = bT[inv90]  # the SAC read through a quarter turn
    r30, r45, r60 = rot[:h], rot[h : 2 * h], rot[2 * h :]
    # Fourteen small products rather than one large one: OpenBLAS runs these on one thread, and its
    # threading overhead on a large, thin product cost 5x in CPU time on the 2-core reference machine.
    ss = K @ sT
    sss = K @ (sT * sT)
    cross = [K @ (sT * r30), K @ (sT * r45), K @ (sT * r60), K @ (sT * gT),
             K @ (gT * r30), K @ (gT * r45), K @ (gT * r60)]  # fmt: skip
    sr3 = [K @ r30, K @ r45, K @ r60]
    sr = [sr3[0], sr3[1], sr3[2], ss, sr3[0], sr3[1], sr3[2]]
    a = area[:, None]
    mean = ss / a
    var = sss / a - mean * mean
    cols = []
    if correlation == "deepmind":
        for x, r in zip(cross, sr, strict=True):
            cols.append((x / a - mean * r / a) / (var + _DM_EPS))
    else:
        srr3 = [K @ (r30 * r30), K @ (r45 * r45), K @ (r60 * r60)]
        srr = [srr3[0], srr3[1], srr3[2], sss, srr3[0], srr3[1], srr3[2]]
        for x, r, rr in zip(cross, sr, srr, strict=True):
            rm = r / a
            with np.errstate(invalid="ignore", divide="ignore"):
                cols.append((x / a - mean * rm) / np.sqrt(var * (rr / a - rm * rm)))
    return np.stack(cols, axis=-1).transpose(1, 0, 2)


def _combine(corr: FloatArray, min_max: bool) -> tuple[FloatArray, FloatArray]:
    c = {a: corr[..., j] for j, a in enumerate(ANGLES)}
    if min_max:
        s60 = np.minimum(c[60], c[120]) - np.maximum(np.maximum(c[30], c[90]), c[150])
        s90 = c[90] - np.maximum(c[45], c[135])
    else:
        s60 = (c[60] + c[120]) / 2 - (c[30] + c[90] + c[150]) / 3
        s90 = c[90] - (c[45] + c[135]) / 2
    return s60, s90


def _best(score: FloatArray, radii: FloatArray) -> tuple[FloatArray, FloatArray]:
    filled = np.where(np.isnan(score), -np.inf, score)
    k = np.argmax(filled, axis=-1)
    best = np.take_along_axis(score, k[..., None], axis=-1)[..., 0]
    return best, np.where(np.isnan(best), np.nan, np.asarray(radii)[k])


def grid_scores(
    ratemaps: ArrayLike,
    *,
    sac: ArrayLike | None = None,
    extent: ArrayLike | None = None,
    nan_mode: str = "exclude",
    min_max: bool = False,
    correlation: str = "deepmind",
    inner_radius: float = 0.2,
    outer_radii: Sequence[float] | None = None,
    workers: int | None = None,
    with_hexagonality: bool = False,
) -> dict[str, FloatArray]:
    """60 and 90 degree gridness, best annuli, grid spacing and orientation of each map.

    Parameters
    ----------
    ratemaps : (..., n, n) float array
        Square rate maps, NaN where unvisited.
    sac : (..., 2n - 1, 2n - 1) float array, optional, keyword-only
        Their autocorrelograms, if already computed (see :func:`gridstats.autocorrelograms`).
    extent : ((xmin, xmax), (ymin, ymax)) metres, optional, keyword-only
        Arena of the maps; needed for ``spacing`` in metres. With it, peaks, spacing and orientation
        are measured in metres; if it makes the bins non-square, one warning says that the gridness
        scores (rotations on the bin grid) are distorted.
    nan_mode : {"exclude", "zero"}, keyword-only
        How the SAC treats unvisited bins (see :func:`gridstats.autocorrelograms`). ``"zero"`` with the
        defaults below reproduces DeepMind's ``GridScorer.get_scores`` (tested to 1e-9 against a
        transcription of it, noise-free place fields included).
    min_max : bool, keyword-only
        Use the Sargolini et al. 2006 / BNT formula ``min(r60, r120) - max(r30, r90, r150)`` (and
        ``r90 - max(r45, r135)``) instead of the means. Default False.
    correlation : {"deepmind", "pearson"}, keyword-only
        Ring correlation (see :func:`ring_correlations`). Default "deepmind".
    inner_radius, outer_radii : keyword-only
        Annuli, in units of n (see :func:`ring_correlations`).
    workers : int, optional, keyword-only
        Threads sharing the batches of maps. Default: one per CPU core.
    with_hexagonality : bool, keyword-only
        Also return ``hex_p2``, ``hex_p4``, ``hex_p6`` and ``hex_share`` (:func:`gridstats.hexagonality`) on
        the ring from ``inner_radius`` to each unit's ``mask_60``, from the same SACs. Default False.

    Returns
    -------
    scores : dict of (...) float64 arrays
        ``score_60`` = mean(r60, r120) - mean(r30, r90, r150) and ``score_90`` = r90 - mean(r45, r135),
        each maximised over the annuli separately; ``mask_60`` and ``mask_90``, the outer radius (units of
        n) of the winning annulus; and ``spacing``, ``spacing_bins``, ``orientation``, ``n_peaks`` from
        :func:`sac_peaks`. Empty, constant, all-NaN or tiny maps (under 4 x 4 bins or under 9 visited
        bins) give NaN (with one warning).

    References
    ----------
    Banino et al. (2018) Vector-based navigation using grid-like representations in artificial agents.
    Nature 557, 429-433. Sargolini et al. (2006) Science 312, 758-762.
    """
    maps = check_maps(ratemaps)
    n = maps.shape[-1]
    if maps.shape[-2] != n:
        raise GridstatsInputError(f"expected square rate maps (..., n, n) for gridness, got shape {maps.shape}")
    if nan_mode not in ("exclude", "zero"):
        raise GridstatsInputError(f"expected nan_mode 'exclude' or 'zero', got {nan_mode!r}")
    if correlation not in ("deepmind", "pearson"):
        raise GridstatsInputError(f"expected correlation 'deepmind' or 'pearson', got {correlation!r}")
    M = 2 * n - 1
    lead = maps.shape[:-2]
    flat = maps.reshape(-1, n, n)
    if sac is not None:
        sac = check_maps(sac, name="sac")
        if sac.shape != lead + (M, M):
            raise GridstatsInputError(f"expected sac of shape {lead + (M, M)}, got {sac.shape}")
        sac = sac.reshape(-1, M, M)
    inner_radius, outer = _check_radii(inner_radius, outer_radii)
    geom = _geometry(n, inner_radius, outer)
    radii = np.asarray(outer)
    bw, bh = bin_size(extent, (n, n))
    # 1 % of aspect turns angles by at most ~0.3 degrees: below that (e.g. an extent taken from the
    # positions' min and max) a warning would be noise.
    if np.isfinite(bw) and abs(bw / bh - 1) > 0.01:
        # The rotations turn the SAC on its grid of bins, which is a true rotation only for square bins.
        warn(f"bins are {bw:.4g} m x {bh:.4g} m (x, y), not square: score_60 and score_90 rotate the SAC in "
             "bin units and are distorted; spacing and orientation are in metres; use bins that match the "
             "arena's aspect for gridness")  # fmt: skip
    names = ("score_60", "score_90", "mask_60", "mask_90") + PEAK_NAMES
    hex_names = tuple(f"hex_p{m}" for m in HEX_ORDERS) + ("hex_share",) if with_hexagonality else ()
    res = {k: np.empty(flat.shape[0]) for k in names + hex_names}
    step = batch_size(M)

    def run(start: int) -> int:
        sl = slice(start, start + step)
        if sac is None:
            b = flat[sl]
            sb = sac_batch(b, np.isfinite(b), nan_mode=nan_mode)
        else:
            sb = sac[sl]
        s60, s90 = _combine(_ring_batch(sb, geom, correlation, symmetric=sac is None), min_max)
        # Tiny maps (under 4 x 4 bins, or under 9 visited bins) have no meaningful annuli: NaN.
        dead = np.isnan(sb[:, n - 1, n - 1]) | (n < 4) | (np.isfinite(flat[sl]).sum(axis=(1, 2)) < 9)
        for key, (best, k) in (("60", _best(s60, radii)), ("90", _best(s90, radii))):
            best[dead] = k[dead] = np.nan
            res["score_" + key][sl], res["mask_" + key][sl] = best, k
        peaks = peaks_batch(sb, bw, bh, 2.0, 0.0, 0.25)
        for key, p in zip(names[4:], peaks, strict=True):
            res[key][sl] = p
        if hex_names:
            frac = ring_power(sb, n, inner_radius, res["mask_60"][sl])  # NaN mask (dead units): NaN
            p2, p4, p6 = (frac[:, m - 1] for m in HEX_ORDERS)
            with np.errstate(invalid="ignore", divide="ignore"):
                share = p6 / (p2 + p4 + p6)
            for key, v in zip(hex_names, (p2, p4, p6, share), strict=True):
                res[key][sl] = v
        return int(dead.sum())

    starts = range(0, flat.shape[0], step)
    n_workers = _n_workers(workers, len(starts))
    if n_workers > 1:
        # Batches are independent and pocketfft and numpy ufuncs release the GIL, so threads can share them.
        with ThreadPoolExecutor(n_workers) as pool:
            n_dead = sum(pool.map(run, starts))
    else:
        n_dead = sum(map(run, starts))
    if n_dead:
        warn(f"{n_dead} of {flat.shape[0]} maps are empty, constant, all-NaN or tiny: their grid scores are NaN")
    n_undefined = int(np.isnan(res["score_60"]).sum()) - n_dead
    if n_undefined > 0:
        warn(f"{n_undefined} of {flat.shape[0]} maps have an undefined gridness (maps of {n} x {n} bins are too "
             "small for the annuli, or their SAC is flat): NaN")  # fmt: skip
    return {k: v.reshape(lead) for k, v in res.items()}


def _n_workers(workers: int | None, n_tasks: int) -> int:
    if workers is None or workers < 1:
        workers = os.cpu_count() or 1
    return max(1, min(int(workers), n_tasks))
