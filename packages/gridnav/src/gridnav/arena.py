"""The training arena as the step function's header gives it: polygons in metres (datasets/FORMAT.md, "Arena
geometry"), with the two queries the explorer and the homing runs need, inside and clearance.

Only a point-in-polygon test and distances to segments, vectorised over points, so that gridnav reads any arena
trajgen writes without importing it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gridnav.errors import GridnavError

__all__ = ["Arena"]


def _ring(points) -> np.ndarray:
    ring = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(ring) < 3:
        raise GridnavError(f"expected an arena polygon of at least 3 vertices, got {len(ring)}; export the network "
                           "again (its header's geometry is damaged)")
    return ring


def _inside(ring: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Even-odd rule: (n,) bool for points (n, 2) against the closed ring (m, 2)."""
    a, b = ring, np.roll(ring, -1, axis=0)
    x, y = p[:, None, 0], p[:, None, 1]
    crosses = (a[None, :, 1] > y) != (b[None, :, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at = a[None, :, 0] + (y - a[None, :, 1]) * (b[None, :, 0] - a[None, :, 0]) / (b[None, :, 1] - a[None, :, 1])
    return (crosses & (x < x_at)).sum(-1) % 2 == 1


@dataclass(frozen=True)
class Arena:
    """The free area of an arena: an outer boundary, holes (obstacles) and wall segments, in metres.

    Attributes
    ----------
    boundary : numpy.ndarray of shape (m, 2), metres
        The outer polygon, closed implicitly.
    holes : tuple of numpy.ndarray of shape (k, 2), metres
        Obstacles' outlines.
    segments : numpy.ndarray of shape (s, 2, 2), metres
        Every wall face: the boundary's and the holes' edges and the inner walls.
    extent : numpy.ndarray of shape (2, 2), metres
        ``[[xmin, xmax], [ymin, ymax]]``.
    """

    boundary: np.ndarray
    holes: tuple[np.ndarray, ...]
    segments: np.ndarray
    extent: np.ndarray

    @classmethod
    def from_geometry(cls, geometry: dict, extent=None) -> Arena:
        """From the ``geometry`` block (datasets/FORMAT.md); a rectangle of ``extent`` when it has no boundary."""
        if geometry.get("boundary_m"):
            boundary = _ring(geometry["boundary_m"])
        elif extent is not None:
            (x0, x1), (y0, y1) = np.asarray(extent, dtype=np.float64).reshape(2, 2)
            boundary = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
        else:
            raise GridnavError("expected an arena geometry with boundary_m or an extent, got neither")
        holes = tuple(_ring(h) for h in geometry.get("holes_m") or [])
        edges = [np.stack([r, np.roll(r, -1, axis=0)], axis=1) for r in (boundary, *holes)]
        for wall in geometry.get("walls_m") or []:
            w = np.asarray(wall, dtype=np.float64).reshape(-1, 2)
            if len(w) >= 2:
                edges.append(np.stack([w[:-1], w[1:]], axis=1))
        segments = np.concatenate(edges)
        lo, hi = boundary.min(0), boundary.max(0)
        return cls(boundary, holes, segments, np.stack([lo, hi], axis=1))

    def inside(self, points) -> np.ndarray:
        """Whether points (..., 2) m lie in the free area (inside the boundary, outside every hole): (...,) bool."""
        p = np.asarray(points, dtype=np.float64)
        flat = p.reshape(-1, 2)
        ok = _inside(self.boundary, flat)
        for hole in self.holes:
            ok &= ~_inside(hole, flat)
        return ok.reshape(p.shape[:-1])

    def clearance(self, points) -> np.ndarray:
        """Distance (m) from points (..., 2) to the nearest wall face, negative outside the free area: (...,)."""
        p = np.asarray(points, dtype=np.float64)
        flat = p.reshape(-1, 2)
        a, b = self.segments[None, :, 0], self.segments[None, :, 1]
        ab = b - a
        t = np.clip(((flat[:, None] - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300), 0.0, 1.0)
        d = np.linalg.norm(flat[:, None] - (a + t[..., None] * ab), axis=-1).min(-1)
        return np.where(self.inside(flat), d, -d).reshape(p.shape[:-1])

    def draw_point(self, rng: np.random.Generator, clearance_m: float, tries: int = 10_000) -> np.ndarray:
        """A point (2,) m drawn uniformly over the free area at least ``clearance_m`` from every wall face."""
        (x0, x1), (y0, y1) = self.extent
        for _ in range(max(1, tries // 100)):
            pts = np.stack([rng.uniform(x0, x1, 100), rng.uniform(y0, y1, 100)], axis=1)
            ok = np.flatnonzero(self.clearance(pts) >= clearance_m)
            if len(ok):
                return pts[ok[0]]
        raise GridnavError(f"expected an arena with room for a point {clearance_m:g} m from every wall, got none in "
                           f"{tries} draws over x [{x0:g}, {x1:g}] y [{y0:g}, {y1:g}] m; use a larger arena")
