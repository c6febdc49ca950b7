"""The arena's free area, from the manifest's ``geometry`` block (``datasets/FORMAT.md``, "Arena geometry").

numpy only: a point-in-polygon test (even-odd rule) and rejection sampling, enough to place cells inside a circle or
around an obstacle. It lives on the model floor because :class:`slgcm.model.cells.PlaceCells` needs it and the data
floor (which reads the manifest) sits above the model floor; :mod:`slgcm.data.manifest` uses :func:`parse_geometry`
to check the block it reads.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

__all__ = ["GEOMETRY_VERSIONS", "Geometry", "GeometryError", "geometry_from_json", "parse_geometry",
           "points_in_polygon"]

GEOMETRY_VERSIONS = (1,)
#: How far (m) the boundary's bounding box may sit from ``extent_m``, and a polygon vertex from another when two
#: geometries are compared: writers round the JSON (a circle's 64-gon is computed, then printed), a millimetre is
#: far below the place fields' widths (≥ 1 cm).
TOLERANCE_M = 1e-3
#: Proposals drawn at most before the free area is called empty (a tenth of a second of numpy per million).
MAX_PROPOSALS = 10_000_000
#: Proposals drawn at most at once (16 MB of float64 pairs).
MAX_BATCH = 1 << 20


class GeometryError(ValueError):
    """A geometry block of the wrong form; the message reads "X, got Y" and the caller adds where it was."""


def points_in_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Whether each point lies inside ``polygon``, by the even-odd rule (a horizontal ray crossing its edges).

    Parameters
    ----------
    points : numpy.ndarray of shape (..., 2)
    polygon : numpy.ndarray of shape (K, 2), K >= 3, first vertex not repeated (a repeat is harmless)

    Returns
    -------
    numpy.ndarray of bool, shape (...)

    Notes
    -----
    Vectorised over the points, looped over the K edges, so memory stays O(points) for a 64-gon. A point exactly on
    an edge may fall either way; uniform draws land there with probability zero.
    """
    p = np.asarray(points, dtype=np.float64)
    x, y = p[..., 0], p[..., 1]
    poly = np.asarray(polygon, dtype=np.float64)
    inside = np.zeros(x.shape, dtype=bool)
    x0, y0 = poly[-1]
    for x1, y1 in poly:
        # the edge counts when it straddles the ray's height (half-open, so a vertex on the ray counts once)
        straddles = (y0 > y) != (y1 > y)
        if straddles.any():
            with np.errstate(divide="ignore", invalid="ignore"):
                x_cross = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
            inside ^= straddles & (x < x_cross)
        x0, y0 = x1, y1
    return inside


def _area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _canonical(poly: np.ndarray) -> np.ndarray:
    """The same polygon counter-clockwise from its lowest-leftmost vertex, a closing repeat dropped: two writings of
    one polygon become the same array."""
    if len(poly) > 3 and np.allclose(poly[0], poly[-1], atol=TOLERANCE_M):
        poly = poly[:-1]
    if _area(poly) < 0:
        poly = poly[::-1]
    start = min(range(len(poly)), key=lambda i: (round(poly[i, 1] / TOLERANCE_M), round(poly[i, 0] / TOLERANCE_M)))
    return np.roll(poly, -start, axis=0)


def _same_polygon(a: np.ndarray, b: np.ndarray) -> bool:
    a, b = _canonical(a), _canonical(b)
    return a.shape == b.shape and bool(np.allclose(a, b, atol=TOLERANCE_M, rtol=0.0))


@dataclass(frozen=True, eq=False)
class Geometry:
    """The free area of an arena: inside ``boundary``, outside every one of ``holes``.

    Attributes
    ----------
    boundary : numpy.ndarray of shape (K, 2), metres
    holes : tuple of numpy.ndarray of shape (K_i, 2), metres
    extent : numpy.ndarray of shape (2, 2)
        ``extent_m``, ``[[xmin, xmax], [ymin, ymax]]``.
    block : dict
        The block as read; :meth:`to_json` is what travels into checkpoints and activation files.
    """

    boundary: np.ndarray
    holes: tuple[np.ndarray, ...]
    extent: np.ndarray
    block: dict

    def to_json(self) -> str:
        """The block as JSON, keys in the order of the manifest: the ``geometry`` key of docs/activations.md."""
        return json.dumps(self.block)

    @property
    def shape(self) -> str | None:
        """``square``, ``rectangle``, ``circle`` or ``polygon`` (informative only: the polygons define the area)."""
        return self.block.get("shape")

    @classmethod
    def rectangle(cls, extent) -> Geometry:
        """The free area of a dataset without a geometry block: the whole ``arena`` rectangle."""
        (x0, x1), (y0, y1) = np.asarray(extent, dtype=np.float64).reshape(2, 2)
        boundary = [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
        return parse_geometry({"version": 1, "shape": "rectangle", "extent_m": [[x0, x1], [y0, y1]],
                               "boundary_m": boundary, "holes_m": []})

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Whether each point (..., 2) lies in the free area (inside the boundary, outside every hole)."""
        inside = points_in_polygon(points, self.boundary)
        for hole in self.holes:
            inside &= ~points_in_polygon(points, hole)
        return inside

    def outside(self, points: np.ndarray, tolerance_m: float = 0.0) -> np.ndarray:
        """Whether each point lies outside the free area by more than ``tolerance_m``.

        Parameters
        ----------
        points : numpy.ndarray of shape (..., 2), metres
        tolerance_m : float
            A point outside the free area (beyond the boundary, or inside a hole) counts only when it is farther
            than this from every edge of the boundary and of the holes (m).

        Returns
        -------
        numpy.ndarray of bool, shape (...)
        """
        p = np.asarray(points, dtype=np.float64)
        out = ~self.contains(p)
        if tolerance_m > 0 and out.any():
            q = p[out]
            near = np.zeros(len(q), dtype=bool)
            for poly in (self.boundary, *self.holes):
                a, b = poly, np.roll(poly, -1, axis=0)
                for (ax, ay), (bx, by) in zip(a, b, strict=True):
                    dx, dy = bx - ax, by - ay
                    s = np.clip(((q[:, 0] - ax) * dx + (q[:, 1] - ay) * dy) / max(dx * dx + dy * dy, 1e-300), 0, 1)
                    near |= np.hypot(q[:, 0] - ax - s * dx, q[:, 1] - ay - s * dy) <= tolerance_m
            out[out] = ~near
        return out

    def sample(self, n: int, rng: np.random.Generator, box=None) -> np.ndarray:
        """``n`` points (n, 2) uniform over the free area, by rejection from ``box`` (default ``extent``).

        Proposals are ``box[:, 0] + rng.uniform(size=(m, 2)) * (box[:, 1] - box[:, 0])`` and are kept in the order
        drawn; the first round draws exactly ``n``, so where the free area is the whole box (a square arena) the
        result is that of a plain uniform draw, bit for bit. Later rounds draw what the acceptance so far says is
        needed: every size is a function of the earlier draws, so the same generator state gives the same points.

        Raises
        ------
        GeometryError
            When ``MAX_PROPOSALS`` proposals gave fewer than ``n`` points (an empty or vanishing free area).
        """
        box = self.extent if box is None else np.asarray(box, dtype=np.float64).reshape(2, 2)
        lo, width = box[:, 0], box[:, 1] - box[:, 0]
        kept: list[np.ndarray] = []
        have = drawn = 0
        m = n
        while have < n:
            if drawn >= MAX_PROPOSALS:
                raise GeometryError(f"a free area that holds {n} random points, got {have} of {drawn} proposals "
                                    f"over {box.tolist()} m inside it: the holes cover (nearly) all the boundary")
            proposals = lo + rng.uniform(size=(m, 2)) * width
            inside = proposals[self.contains(proposals)]
            kept.append(inside)
            have, drawn = have + len(inside), drawn + m
            # what the acceptance so far says is missing, with a margin; ten times more while nothing was accepted
            m = math.ceil((n - have) * drawn / have * 1.2) + 16 if have else 10 * drawn
            m = min(m, MAX_BATCH)
        return np.concatenate(kept)[:n]

    def same_free_area(self, other: Geometry) -> bool:
        """Whether two geometries bound the same free area: the same boundary and the same holes, each to within
        ``TOLERANCE_M`` per vertex, whatever vertex each polygon starts from or its orientation. ``shape``,
        ``walls_m`` and ``clearance_m`` are not compared: place cells depend on the free area only."""
        if not _same_polygon(self.boundary, other.boundary) or len(self.holes) != len(other.holes):
            return False
        left = list(other.holes)
        for hole in self.holes:
            match = next((i for i, h in enumerate(left) if _same_polygon(hole, h)), None)
            if match is None:
                return False
            left.pop(match)
        return True


def _points(value, least: int, *, exact: bool = False) -> bool:
    """Whether ``value`` is a JSON list of at least ``least`` (exactly, with ``exact``) finite [x, y] pairs."""
    return (isinstance(value, list) and (len(value) == least if exact else len(value) >= least)
            and all(isinstance(v, list) and len(v) == 2
                    and all(isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in v)
                    for v in value))


def _polygon(value, where: str) -> np.ndarray:
    ok = _points(value, 3)
    poly = np.asarray(value, dtype=np.float64) if ok else None
    if poly is None:
        raise GeometryError(f"{where} to be a polygon, a list of at least 3 finite [x, y] vertices, got "
                            f"{str(value)[:80]}")
    if abs(_area(poly)) <= 1e-12:
        raise GeometryError(f"{where} to enclose an area, got a degenerate polygon {str(value)[:80]}")
    return poly


def parse_geometry(block, arena_extent=None) -> Geometry:
    """Check a ``geometry`` block and return its :class:`Geometry`.

    Parameters
    ----------
    block : dict
        The manifest's ``geometry`` value (:func:`geometry_from_json` reads the JSON string a checkpoint holds).
    arena_extent : array-like of shape (2, 2) or None
        The manifest's ``arena`` bounds, which ``extent_m`` must equal (to 1e-6 m).

    Raises
    ------
    GeometryError
        With a message "X, got Y" naming the key (``geometry.boundary_m`` ...).
    """
    if not isinstance(block, dict):
        raise GeometryError(f"'geometry' to be an object, got {str(block)[:80]}")
    version = block.get("version")
    if version not in GEOMETRY_VERSIONS or isinstance(version, bool):
        raise GeometryError(f"geometry.version in {list(GEOMETRY_VERSIONS)}, got {version!r}")
    shape = block.get("shape")
    if shape is not None and not isinstance(shape, str):
        raise GeometryError(f"geometry.shape to be a string, got {shape!r}")
    ext = block.get("extent_m")
    extent = np.asarray(ext, dtype=np.float64) if _points(ext, 2, exact=True) else np.zeros(0)
    if extent.shape != (2, 2) or not (extent[:, 0] < extent[:, 1]).all():
        raise GeometryError(f"geometry.extent_m to be [[xmin, xmax], [ymin, ymax]] with xmin < xmax and ymin < ymax, "
                            f"got {str(ext)[:80]}")
    if arena_extent is not None and not np.allclose(extent, np.asarray(arena_extent, np.float64), rtol=0.0,
                                                    atol=1e-6):
        raise GeometryError(f"geometry.extent_m equal to the arena bounds {np.asarray(arena_extent).tolist()}, got "
                            f"{extent.tolist()}")
    boundary = _polygon(block.get("boundary_m"), "geometry.boundary_m")
    bbox = np.stack([boundary.min(0), boundary.max(0)], 1)
    if not np.allclose(bbox, extent, rtol=0.0, atol=TOLERANCE_M):
        raise GeometryError(f"geometry.boundary_m with the bounding box extent_m {extent.tolist()}, got "
                            f"{np.round(bbox, 6).tolist()}")
    holes_raw = block.get("holes_m", [])
    if not isinstance(holes_raw, list):
        raise GeometryError(f"geometry.holes_m to be a list of polygons, got {str(holes_raw)[:80]}")
    holes = tuple(_polygon(h, f"geometry.holes_m[{i}]") for i, h in enumerate(holes_raw))
    walls = block.get("walls_m", [])
    if not isinstance(walls, list) or not all(_points(w, 2) for w in walls):
        raise GeometryError(f"geometry.walls_m to be a list of polylines of at least 2 finite [x, y] points, got "
                            f"{str(walls)[:80]}")
    clearance = block.get("clearance_m")
    if clearance is not None and not (isinstance(clearance, (int, float)) and not isinstance(clearance, bool)
                                      and math.isfinite(clearance) and clearance >= 0):
        raise GeometryError(f"geometry.clearance_m to be a finite number >= 0, got {clearance!r}")
    return Geometry(boundary=boundary, holes=holes, extent=extent, block=block)


def geometry_from_json(text: str, arena_extent=None) -> Geometry:
    """:func:`parse_geometry` of the JSON string :meth:`Geometry.to_json` wrote (a checkpoint's ``geometry``)."""
    try:
        block = json.loads(text)
    except json.JSONDecodeError as exc:
        raise GeometryError(f"'geometry' to be the JSON of an object, got {exc}") from None
    return parse_geometry(block, arena_extent)
