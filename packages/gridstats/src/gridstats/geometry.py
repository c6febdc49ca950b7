"""The arena's walls and free area as polygons (``datasets/FORMAT.md``, "Arena geometry"), rasterised on the bins.

An activations file may carry the dataset's ``geometry`` block (docs/activations.md): the boundary, the holes
(inner walls and obstacles) and the walls of the border score, as polygons and polylines in metres in the world
frame. This module parses and checks that block (:func:`parse_geometry`) and rasterises it on the bins of the rate
maps with a point-in-polygon test and point-to-segment distances alone (numpy only, vectorised over bins):
:func:`free_mask` says which bins lie in the free area, :func:`wall_distances` how far each bin is from each wall.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import Extent, FloatArray, GridstatsInputError, check_bins, check_extent

__all__ = ["Geometry", "parse_geometry", "points_in_polygon", "polyline_distance", "bin_centres", "free_mask",
           "wall_distances"]  # fmt: skip

VERSION = 1
# Points per block of the vectorised tests: bounds the (points, vertices) temporaries to a few MB.
_CHUNK = 8192

Points = tuple[tuple[float, float], ...]


@dataclasses.dataclass(frozen=True)
class Geometry:
    """A checked ``geometry`` block; the fields are the block's keys (tuples, so the object is hashable).

    Attributes
    ----------
    version : int
        1.
    shape : str
        What the boundary was made from (``square``, ``rectangle``, ``circle``, ``polygon``); informative only.
    extent_m : ((xmin, xmax), (ymin, ymax)) floats, metres
        The bounding box of ``boundary_m``.
    boundary_m : (V, 2) tuple of (x, y), metres
        The inner face of the outer wall, a simple polygon (V >= 3), first vertex not repeated.
    holes_m : tuple of (V_k, 2) tuples, metres
        The footprint of every inner wall and obstacle (each V_k >= 3); may be empty.
    walls_m : tuple of (K_w, 2) tuples, metres
        The walls of the border score, each a polyline of K_w >= 2 points (closed when its first and last
        points are equal).
    clearance_m : float, metres
        The nearest the agent's centre comes to a wall face.
    """

    version: int
    shape: str
    extent_m: Extent
    boundary_m: Points
    holes_m: tuple[Points, ...]
    walls_m: tuple[Points, ...]
    clearance_m: float

    @property
    def is_its_box(self) -> bool:
        """Whether the arena is its bounding box ``extent_m`` (four corners, no holes): a square or a rectangle,
        whose walls are the map's edges, so the border score is the standard one (Solstad et al.)."""
        (x0, x1), (y0, y1) = self.extent_m
        corners = {(x0, y0), (x1, y0), (x1, y1), (x0, y1)}
        close = all(any(abs(x - cx) < 1e-9 and abs(y - cy) < 1e-9 for cx, cy in corners) for x, y in self.boundary_m)
        return not self.holes_m and len(self.boundary_m) == 4 and close

    def to_dict(self) -> dict[str, Any]:
        """The block as JSON values (lists), the keys of ``datasets/FORMAT.md``."""
        return json.loads(json.dumps(dataclasses.asdict(self)))


def _points(value: Any, name: str, least: int) -> Points:
    """``value`` as a tuple of ``least`` or more finite (x, y) pairs, or an input error naming ``name``."""
    what = f"geometry {name} as a list of at least {least} [x, y] points in metres"
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):  # ragged nesting
        arr = np.asarray(None)
    if arr.dtype.kind not in "iuf" or arr.ndim != 2 or arr.shape[1] != 2:
        shown = " ".join(json.dumps(value, default=str).split())[:60]
        raise GridstatsInputError(f"expected {what}, got {shown}")
    if arr.shape[0] < least:
        raise GridstatsInputError(f"expected {what}, got {arr.shape[0]} points")
    arr = arr.astype(np.float64)
    if not np.isfinite(arr).all():
        raise GridstatsInputError(f"expected finite numbers in {what}, got {int((~np.isfinite(arr)).sum())} "
                                  "NaN or infinite values")  # fmt: skip
    return tuple((float(x), float(y)) for x, y in arr)


def _list_of(value: Any, name: str, least_items: int, least_points: int) -> tuple[Points, ...]:
    if not isinstance(value, list) or len(value) < least_items:
        shown = " ".join(json.dumps(value, default=str).split())[:60]
        raise GridstatsInputError(f"expected geometry {name} as a list of at least {least_items} lists of [x, y] "
                                  f"points, got {shown}")  # fmt: skip
    return tuple(_points(v, f"{name}[{i}]", least_points) for i, v in enumerate(value))


def parse_geometry(block: str | bytes | Mapping[str, Any] | Geometry) -> Geometry:
    """Check a ``geometry`` block (``datasets/FORMAT.md``, "Arena geometry") and return it as a :class:`Geometry`.

    Parameters
    ----------
    block : str, bytes, mapping or Geometry
        The block as JSON text (as activation files store it; a JSON string holding that text is read too),
        or already parsed. Keys beyond those of version 1 are ignored.

    Returns
    -------
    geometry : Geometry

    Raises
    ------
    GridstatsInputError
        One line "expected ..., got ...": not a JSON object, a version other than 1, a missing key, a polygon
        with fewer than 3 vertices (a wall with fewer than 2 points), a non-finite number, an invalid
        ``extent_m`` or a negative ``clearance_m``.
    """
    if isinstance(block, Geometry):
        return block
    d: Any = block
    try:
        for _ in range(2):  # JSON text, or a JSON string holding it
            if isinstance(d, (bytes, bytearray)):
                d = bytes(d).decode()
            if isinstance(d, str):
                d = json.loads(d)
    except ValueError:  # UnicodeDecodeError and JSONDecodeError alike
        pass
    if not isinstance(d, Mapping):
        shown = block[:60] if isinstance(block, (str, bytes)) else " ".join(str(block).split())[:60]
        raise GridstatsInputError(f"expected 'geometry' to be a JSON object in a string, got {shown!r}")
    missing = [k for k in (f.name for f in dataclasses.fields(Geometry)) if k not in d]
    if missing:
        raise GridstatsInputError(f"expected geometry keys {missing}, got keys {sorted(d)}")
    version = d["version"]
    if type(version) is not int or version != VERSION:
        raise GridstatsInputError(f"expected geometry version {VERSION}, got {version!r}; this gridstats reads "
                                  f"version {VERSION} only")  # fmt: skip
    if not isinstance(d["shape"], str) or not d["shape"]:
        raise GridstatsInputError(f"expected geometry shape as a name (e.g. 'circle'), got {d['shape']!r}")
    extent = check_extent(d["extent_m"], name="geometry extent_m")
    clearance = d["clearance_m"]
    if isinstance(clearance, bool) or not isinstance(clearance, (int, float)) or not 0 <= clearance < np.inf:
        raise GridstatsInputError(f"expected geometry clearance_m as a finite number of metres >= 0, got {clearance!r}")
    return Geometry(
        version=VERSION,
        shape=d["shape"],
        extent_m=extent,
        boundary_m=_points(d["boundary_m"], "boundary_m", 3),
        holes_m=_list_of(d["holes_m"], "holes_m", 0, 3),
        walls_m=_list_of(d["walls_m"], "walls_m", 1, 2),
        clearance_m=float(clearance),
    )


def points_in_polygon(points: ArrayLike, polygon: ArrayLike) -> NDArray[np.bool_]:
    """Whether each point lies inside a polygon, by the even-odd rule (ray casting towards +x).

    Parameters
    ----------
    points : (..., 2) float array, metres
    polygon : (V, 2) float array, metres
        Vertices in order (either orientation), the first not repeated at the end; V >= 3.

    Returns
    -------
    inside : (...) bool array
        A point is inside when a ray from it towards +x crosses the polygon's edges an odd number of times.
        Points exactly on an edge may fall either way.
    """
    p = np.asarray(points, dtype=np.float64)
    poly = np.asarray(polygon, dtype=np.float64)
    flat = p.reshape(-1, 2)
    xi, yi = poly[:, 0], poly[:, 1]
    xj, yj = np.roll(xi, -1), np.roll(yi, -1)  # edge k runs from vertex k to vertex k + 1
    dy = np.where(yj == yi, 1.0, yj - yi)  # such edges never straddle the ray: any non-zero divisor will do
    out = np.empty(flat.shape[0], dtype=bool)
    for start in range(0, flat.shape[0], _CHUNK):
        x, y = flat[start : start + _CHUNK, :1], flat[start : start + _CHUNK, 1:]
        straddles = (yi > y) != (yj > y)
        crossing = xi + (y - yi) * (xj - xi) / dy  # x where the edge's line meets the ray's height
        out[start : start + _CHUNK] = (straddles & (x < crossing)).sum(axis=1) % 2 == 1
    return out.reshape(p.shape[:-1])


def polyline_distance(points: ArrayLike, polyline: ArrayLike) -> FloatArray:
    """Distance from each point to the nearest point of a polyline (its segments, ends included).

    Parameters
    ----------
    points : (..., 2) float array, metres
    polyline : (K, 2) float array, metres
        K >= 2 points; segment k joins point k to point k + 1 (a closed wall repeats its first point at the end).

    Returns
    -------
    distance : (...) float64 array, metres
    """
    p = np.asarray(points, dtype=np.float64)
    line = np.asarray(polyline, dtype=np.float64)
    flat = p.reshape(-1, 2)
    a, ab = line[:-1], np.diff(line, axis=0)  # (S, 2): start and direction of each segment
    length2 = (ab * ab).sum(axis=1)
    safe = np.where(length2 > 0, length2, 1.0)  # a zero-length segment is its start point (t = 0)
    out = np.empty(flat.shape[0])
    for start in range(0, flat.shape[0], _CHUNK):
        ap = flat[start : start + _CHUNK, None, :] - a[None]  # (P, S, 2)
        t = np.clip((ap * ab).sum(axis=-1) / safe, 0.0, 1.0)
        gap = ap - t[..., None] * ab
        out[start : start + _CHUNK] = np.sqrt((gap * gap).sum(axis=-1)).min(axis=1)
    return out.reshape(p.shape[:-1])


def bin_centres(extent: ArrayLike, bins: int | tuple[int, int]) -> FloatArray:
    """Centres of the rate-map bins.

    Parameters
    ----------
    extent : ((xmin, xmax), (ymin, ymax)) floats, metres
    bins : int or (ny, nx) ints

    Returns
    -------
    centres : (ny, nx, 2) float64 array, metres
        ``centres[iy, ix] = (x, y)`` of bin ``(iy, ix)``, the layout of a rate map (row = y bin).
    """
    (x0, x1), (y0, y1) = check_extent(extent)
    ny, nx = check_bins(bins)
    x = x0 + (np.arange(nx) + 0.5) * ((x1 - x0) / nx)
    y = y0 + (np.arange(ny) + 0.5) * ((y1 - y0) / ny)
    return np.stack(np.meshgrid(x, y, indexing="xy"), axis=-1)


def free_mask(geometry: Geometry, extent: ArrayLike, bins: int | tuple[int, int]) -> NDArray[np.bool_]:
    """Which bins lie in the free area: their centre inside ``boundary_m`` and outside every polygon of ``holes_m``.

    Parameters
    ----------
    geometry : Geometry
    extent : ((xmin, xmax), (ymin, ymax)) floats, metres
        Extent of the rate maps (the geometry's ``extent_m`` by default, but any other works).
    bins : int or (ny, nx) ints

    Returns
    -------
    free : (ny, nx) bool array
        ``free[iy, ix]``, row = y bin, as the rate maps.
    """
    c = bin_centres(extent, bins)
    free = points_in_polygon(c, geometry.boundary_m)
    for hole in geometry.holes_m:
        free &= ~points_in_polygon(c, hole)
    return free


def wall_distances(geometry: Geometry, extent: ArrayLike, bins: int | tuple[int, int], *,
                   in_bins: bool = False) -> FloatArray:  # fmt: skip
    """Distance from each bin centre to each wall of ``walls_m`` (its nearest segment).

    Parameters
    ----------
    geometry : Geometry
    extent : ((xmin, xmax), (ymin, ymax)) floats, metres
    bins : int or (ny, nx) ints
    in_bins : bool, keyword-only
        Divide by the bin side (the geometric mean of width and height for non-square bins), the unit of
        :func:`gridstats.border_scores`' ``wall_distance``. Default False (metres).

    Returns
    -------
    distance : (n_walls, ny, nx) float64 array, metres (or bins)

    Notes
    -----
    The scorers pass these distances to :func:`gridstats.border_scores` only when the arena is not its bounding
    box (:attr:`Geometry.is_its_box`): in a square or a rectangle the standard score, whose walls are the edges of
    the visited region, is the same up to the divisor's half bin for an odd number of visited rows or columns,
    and keeping it leaves the scores of square arenas what they were before geometries.
    """
    c = bin_centres(extent, bins)
    d = np.stack([polyline_distance(c, wall) for wall in geometry.walls_m])
    if in_bins:
        (x0, x1), (y0, y1) = check_extent(extent)
        ny, nx = check_bins(bins)
        d /= np.sqrt((x1 - x0) / nx * ((y1 - y0) / ny))
    return d
