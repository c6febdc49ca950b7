"""Head-direction tuning: tuning curves, mean resultant length, preferred direction, Rayleigh test."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import FloatArray, GridstatsInputError, as_float_array
from .ratemaps import accumulate

__all__ = ["hd_scores", "hd_index", "hd_from_sums"]


def hd_scores(headings: ArrayLike, activations: ArrayLike, *, bins: int = 36, correct_binning: bool = True,
              rayleigh: bool = True) -> dict[str, Any]:  # fmt: skip
    """Head-direction tuning of every unit.

    Parameters
    ----------
    headings : (...) float array, radians
        Heading of each sample, counter-clockwise from +x; any range (wrapped to [0, 2π)).
    activations : (..., U) or (...) float array
        Same leading shape as ``headings``.
    bins : int, keyword-only
        Number of direction bins over [0, 2π). Default 36 (10 degrees).
    correct_binning : bool, keyword-only
        Multiply the resultant length by ``(Δ/2) / sin(Δ/2)`` (Δ the bin width) to undo the shrinkage
        caused by grouping directions into bins (Zar 1999, eq. 26.13). Default True.
    rayleigh : bool, keyword-only
        Also compute the Rayleigh-test p-value. Default True.

    Returns
    -------
    scores : dict
        ``tuning`` (U, bins) mean activation per direction bin, NaN where unvisited; ``bin_centres``
        (bins,) radians; ``mvl`` (U,) mean resultant vector length in [0, 1] of the tuning curve,
        ``|Σ r_k e^{iθ_k}| / Σ r_k`` over visited bins; ``preferred`` (U,) degrees in [0, 360), the angle
        of that vector; ``rayleigh_p`` (U,), Zar's approximation of the Rayleigh p-value with the Kish
        effective sample size ``(Σ w)² / Σ w²`` of the per-sample weights (samples are not independent in
        time, so treat it as a lower bound and prefer shuffles). A curve with negative values is shifted
        to a minimum of 0 first. A single unit (no unit axis) gives (bins,) and scalars.

    References
    ----------
    Zar (1999) Biostatistical Analysis, 4th ed., ch. 26-27. Taube, Muller & Ranck (1990) J. Neurosci. 10, 420-435.
    """
    hd = as_float_array(headings, name="headings")
    act = as_float_array(activations, name="activations")
    if int(bins) < 4:
        raise GridstatsInputError(f"expected bins >= 4, got {bins!r}")
    bins = int(bins)
    if act.shape == hd.shape:
        single, act = True, act.reshape(-1, 1)
    elif act.shape[:-1] == hd.shape:
        single, act = False, act.reshape(-1, act.shape[-1])
    else:
        raise GridstatsInputError(
            f"expected activations of shape {hd.shape} + (units,) to match headings {hd.shape}, got {act.shape}"
        )
    idx = hd_index(hd.reshape(-1), bins)
    [(sums, counts)], sumsq = accumulate(act, [(idx, bins)], sumsq_of=0 if rayleigh else None)
    out = hd_from_sums(sums, counts, bins, correct_binning=correct_binning, sumsq=sumsq)
    if single:
        out = {k: (v if k == "bin_centres" else v[0]) for k, v in out.items()}
    return out


def hd_index(headings: NDArray[np.floating], bins: int) -> NDArray[np.int64]:
    """Direction bin of each heading (radians, any range), -1 where not finite."""
    width = 2 * np.pi / bins
    with np.errstate(invalid="ignore"):
        idx = np.floor(np.mod(headings, 2 * np.pi) / width)
    idx = np.where(np.isfinite(idx), np.minimum(idx, bins - 1), -1)
    return idx.astype(np.int64)


def hd_from_sums(sums: FloatArray, counts: NDArray[np.integer], bins: int, *, correct_binning: bool = True,
                 sumsq: FloatArray | None = None) -> dict[str, FloatArray]:  # fmt: skip
    """HD scores from per-bin sums (see :func:`hd_scores`); ``sumsq`` (per-unit sum of squares) adds the p-value."""
    width = 2 * np.pi / bins
    with np.errstate(invalid="ignore", divide="ignore"):
        tuning = sums / counts
    tuning[np.broadcast_to(counts == 0, tuning.shape)] = np.nan
    centres = (np.arange(bins) + 0.5) * width
    lo = np.nanmin(np.where(np.isnan(tuning), np.inf, tuning), axis=1)
    shift = np.where(np.isfinite(lo) & (lo < 0), lo, 0.0)
    r = np.nan_to_num(tuning - shift[:, None])
    z = r @ np.exp(1j * centres)
    with np.errstate(invalid="ignore", divide="ignore"):
        mvl = np.abs(z) / r.sum(axis=1)
    if correct_binning:
        mvl = np.minimum(mvl * (width / 2) / np.sin(width / 2), 1.0)
    preferred = np.degrees(np.angle(z)) % 360.0
    preferred[~np.isfinite(mvl)] = np.nan
    out = {"tuning": tuning, "bin_centres": centres, "mvl": mvl, "preferred": preferred}
    if sumsq is not None:
        # Weights w = a - shift per sample: their sum and sum of squares follow from those of a.
        N = np.broadcast_to(counts, sums.shape).sum(axis=1).astype(np.float64)
        s1 = sums.sum(axis=1)
        w1 = s1 - N * shift
        w2 = sumsq - 2 * shift * s1 + N * shift**2
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            n = w1 * w1 / w2
            R = mvl * n
            p = np.exp(np.sqrt(1 + 4 * n + 4 * (n * n - R * R)) - (1 + 2 * n))
        out["rayleigh_p"] = np.clip(p, 0.0, 1.0)
    return out
