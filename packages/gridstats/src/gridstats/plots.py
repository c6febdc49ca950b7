"""Figures from arrays: rate-map grids, autocorrelogram grids and polar tuning curves (matplotlib, Agg).

Nothing here touches pyplot's global state: figures are ``matplotlib.figure.Figure`` objects drawn on an
Agg canvas, so the module works headless and in threads.
"""

from __future__ import annotations

import io
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import Colormap
from matplotlib.figure import Figure
from numpy.typing import ArrayLike, NDArray

from ._atomic import write_bytes
from ._validation import Extent, GridstatsInputError

__all__ = ["ratemap_grid", "sac_grid", "polar_grid", "spacing_histogram", "share_histogram", "save_figure"]


def _layout(n: int, ncols: int, size: float = 2.2, polar: bool = False) -> tuple[Figure, Any]:
    ncols = max(1, min(ncols, n))
    nrows = max(1, int(np.ceil(n / ncols)))
    fig = Figure(figsize=(size * ncols, size * nrows + 0.3), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, subplot_kw={"projection": "polar"} if polar else None)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    return fig, axes.ravel()[:n]


def _cmap(name: str) -> Colormap:
    from matplotlib import colormaps

    return colormaps[name].with_extremes(bad="white")


def ratemap_grid(maps: ArrayLike, titles: Sequence[str], *, extent: Extent | None = None, ncols: int = 4,
                 suptitle: str | None = None, outline: Sequence[ArrayLike] = ()) -> Figure:  # fmt: skip
    """Grid of rate maps.

    Parameters
    ----------
    maps : (K, ny, nx) float array
        Row = y bin, NaN (white) where unvisited; each map has its own colour scale (min to max).
    titles : sequence of K str
    extent : ((xmin, xmax), (ymin, ymax)) metres, optional, keyword-only
        Axis coordinates; default bins.
    ncols : int, keyword-only
    suptitle : str, optional, keyword-only
    outline : sequence of (V, 2) float arrays, metres, keyword-only
        Closed polygons drawn over every map (the arena's boundary and holes, :mod:`gridstats.geometry`), in
        the coordinates of ``extent`` (x to the right, y up, as the maps); needs ``extent``. Default none.

    Returns
    -------
    fig : matplotlib.figure.Figure
    """
    maps = np.asarray(maps, dtype=np.float64)
    if len(outline) and extent is None:
        raise GridstatsInputError("expected an extent in metres with outline=, got none; the outline is in metres")
    fig, axes = _layout(len(maps), ncols)
    ext = None if extent is None else (extent[0][0], extent[0][1], extent[1][0], extent[1][1])
    for ax, m, t in zip(axes, maps, titles, strict=True):
        ax.imshow(m, origin="lower", cmap=_cmap("viridis"), extent=ext, interpolation="nearest")
        if len(outline) and ext is not None:
            for poly in outline:
                p = np.asarray(poly, dtype=np.float64)
                # clip_on=False: a boundary on the extent's edge (a circle's touching points) is drawn whole.
                ax.plot(np.append(p[:, 0], p[0, 0]), np.append(p[:, 1], p[0, 1]), color="k", lw=0.8, clip_on=False)
            ax.set_xlim(ext[0], ext[1])  # the outline must not widen the axes beyond the map
            ax.set_ylim(ext[2], ext[3])
        ax.set_title(t, fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
    if suptitle:
        fig.suptitle(suptitle, fontsize=10)
    return fig


def sac_grid(sacs: ArrayLike, titles: Sequence[str], *, ncols: int = 4, suptitle: str | None = None) -> Figure:
    """Grid of spatial autocorrelograms, masked outside the largest gridness annulus (radius n bins).

    Parameters
    ----------
    sacs : (K, 2n - 1, 2n - 1) float array
        Shown on a fixed [-1, 1] diverging scale.
    titles : sequence of K str
    ncols : int, keyword-only
    suptitle : str, optional, keyword-only

    Returns
    -------
    fig : matplotlib.figure.Figure
    """
    sacs = np.array(sacs, dtype=np.float64)
    M = sacs.shape[-1]
    n = (M + 1) // 2
    off = np.arange(M) - (n - 1)
    outside = np.hypot(*np.meshgrid(off, off, indexing="ij")) > n
    sacs[:, outside] = np.nan
    fig, axes = _layout(len(sacs), ncols)
    for ax, s, t in zip(axes, sacs, titles, strict=True):
        ax.imshow(s, origin="lower", cmap=_cmap("RdBu_r"), vmin=-1, vmax=1, interpolation="nearest")
        ax.set_title(t, fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_frame_on(False)
    if suptitle:
        fig.suptitle(suptitle, fontsize=10)
    return fig


def polar_grid(tuning: ArrayLike, centres: NDArray[np.floating], titles: Sequence[str], *, ncols: int = 4,
               suptitle: str | None = None) -> Figure:  # fmt: skip
    """Polar plots of head-direction tuning curves.

    Parameters
    ----------
    tuning : (K, bins) float array
        Mean activation per direction bin (NaN gaps are left open).
    centres : (bins,) float array, radians
        Bin centres, counter-clockwise from +x (east).
    titles : sequence of K str
    ncols : int, keyword-only
    suptitle : str, optional, keyword-only

    Returns
    -------
    fig : matplotlib.figure.Figure
    """
    tuning = np.asarray(tuning, dtype=np.float64)
    fig, axes = _layout(len(tuning), ncols, polar=True)
    th = np.append(centres, centres[0] + 2 * np.pi)
    for ax, r, t in zip(axes, tuning, titles, strict=True):
        lo = np.nanmin(r) if np.isfinite(r).any() else 0.0
        rr = np.append(r, r[0]) - min(lo, 0.0)  # radii must be >= 0
        ax.plot(th, rr, color="tab:blue", lw=1.2)
        ax.fill(th, np.nan_to_num(rr), color="tab:blue", alpha=0.2)
        ax.set_title(t, fontsize=8)
        ax.set_yticklabels([])
        ax.tick_params(labelsize=6)
    if suptitle:
        fig.suptitle(suptitle, fontsize=10)
    return fig


def _all_and_above(values_all: ArrayLike, values_above: ArrayLike,
                   edges: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> tuple[Figure, Axes]:
    """A figure with two histograms on one axis: every unit's finite value (grey) and those of the units above
    their gridness null (blue); ``edges(a, b)`` gives the bin edges from the two finite arrays."""
    fig = Figure(figsize=(5.5, 3.2), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    a = np.asarray(values_all, dtype=np.float64)
    b = np.asarray(values_above, dtype=np.float64)
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    # matplotlib's stubs ask for a Sequence[float]; it takes the array as it is.
    bins = cast(Sequence[float], edges(a, b))
    ax.hist(a, bins=bins, color="0.8", label=f"all units ({a.size})")
    ax.hist(b, bins=bins, color="C0", label=f"above the gridness null ({b.size})")
    return fig, ax


def spacing_histogram(spacing_all: ArrayLike, spacing_above: ArrayLike, *, side_m: float,
                      title: str | None = None) -> Figure:  # fmt: skip
    """Histogram of grid spacing: all units with a spacing, and those above their gridness null threshold.

    Parameters
    ----------
    spacing_all, spacing_above : (K,) float arrays, metres
        NaN entries are ignored.
    side_m : float, metres, keyword-only
        Arena side; marked with a third of it, the largest spacing of a multi-field grid (three periods).
    """
    fig, ax = _all_and_above(spacing_all, spacing_above, lambda a, b: np.linspace(
        0.0, max(side_m, a.max() if a.size else 0.0, b.max() if b.size else 0.0), 33))
    ax.axvline(side_m / 3, color="k", ls="--", lw=0.8, label="a third of the side")
    ax.set(xlabel="grid spacing (m)", ylabel="units", title=title or "Autocorrelogram spacing")
    ax.legend(fontsize=8)
    return fig


def share_histogram(share_all: ArrayLike, share_above: ArrayLike, *, title: str | None = None) -> Figure:
    """Histogram of the six-fold share ``hex_share`` (:func:`gridstats.hexagonality`): all units, and those
    above their gridness null threshold.

    Parameters
    ----------
    share_all, share_above : (K,) float arrays, dimensionless in [0, 1]
        ``p6 / (p2 + p4 + p6)``; NaN entries are ignored. 1: hexagonal; 0 with the power at order 4:
        square; stripes spread over every even order (about 1/3).
    title : str, optional, keyword-only
    """
    fig, ax = _all_and_above(share_all, share_above, lambda a, b: np.linspace(0.0, 1.0, 26))
    ax.set(xlabel="six-fold share p6 / (p2 + p4 + p6)", ylabel="units",
           title=title or "Hexagonality of the autocorrelogram ring")  # fmt: skip
    ax.legend(fontsize=8)
    return fig


def save_figure(fig: Figure, stem: str | os.PathLike[str], *, formats: Sequence[str] = ("png", "pdf"),
                dpi: float = 110) -> list[Path]:  # fmt: skip
    """Write ``fig`` as ``stem.png`` and ``stem.pdf``; return the paths.

    Each file is rendered in memory and written atomically (:func:`gridstats._atomic.atomic_write`): a
    full disk raises :class:`gridstats.GridstatsOutputError` and leaves an earlier file of that name whole.
    """
    paths = []
    for fmt in formats:
        buf = io.BytesIO()
        fig.savefig(buf, format=fmt, dpi=dpi)
        paths.append(write_bytes(buf.getvalue(), Path(f"{stem}.{fmt}")))
    return paths
