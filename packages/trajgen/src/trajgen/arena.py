"""Arena geometry: the polygons an :class:`~trajgen.config.ArenaConfig` stands for, and what is computed from them.

Every arena, whatever its shape, becomes one outer boundary (a simple counter-clockwise polygon: the inner face of
the outer wall) and a list of holes (the footprints of inner walls and obstacles). The physics backend builds its
bodies from them, the kinematic backend and the policy measure distances to them, and the dataset's readers get
them in ``manifest.json`` → ``geometry`` (datasets/FORMAT.md, "Arena geometry"). Points are complex numbers
``x + iy`` in metres inside the hot loops, as in :mod:`trajgen.policy`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from trajgen.errors import ConfigError

if TYPE_CHECKING:  # trajgen.config checks an arena through this module, so this one must not import it back
    from trajgen.config import ArenaConfig, EnvConfig, InnerWallConfig, ObstacleConfig

#: Sides of the polygon that stands for a cylinder's footprint (circumscribed, so it holds the cylinder).
CYLINDER_SEGMENTS = 32
#: Grid points per side used to check that the robot fits (in the arena and in its start region).
_FIT_GRID = 161
#: Nodes per side of the table the policy reads distances from (:meth:`ArenaGeometry.table_clearance`).
_TABLE = 512
#: Points measured at once by :meth:`ArenaGeometry.clearance`.
_BLOCK = 8192


def _ring(centre: complex, radius: float, n: int, phase: float) -> np.ndarray:
    """The regular n-gon (n,) complex whose sides touch the circle of ``radius`` from outside, counter-clockwise."""
    k = np.arange(n)
    return centre + radius / math.cos(math.pi / n) * np.exp(1j * (phase + (2 * k + 1) * math.pi / n))


def _rectangle(centre: complex, length: float, width: float, yaw: float) -> np.ndarray:
    """Corners (4,) complex of a ``length`` × ``width`` rectangle turned by ``yaw``, counter-clockwise."""
    half = np.array([1 + 1j, -1 + 1j, -1 - 1j, 1 - 1j]) * 0.5
    corners = half.real * length + 1j * half.imag * width
    return centre + corners[[2, 3, 0, 1]] * np.exp(1j * yaw)


def signed_area(poly: np.ndarray) -> float:
    """Signed area (m²) of the polygon (k,) complex: positive when counter-clockwise."""
    nxt = np.roll(poly, -1)
    return 0.5 * float(np.sum(poly.real * nxt.imag - nxt.real * poly.imag))


def _segments_cross(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Whether segments a–b and c–d properly cross, for broadcast complex arrays (touching ends do not count)."""

    def orient(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
        return np.sign(((q - p).conjugate() * (r - p)).imag)

    return (orient(a, b, c) * orient(a, b, d) < 0) & (orient(c, d, a) * orient(c, d, b) < 0)


def _point_segment_distance(z: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (broadcast) m from the points ``z`` to the segments a–b, all complex."""
    ab = b - a
    t = np.clip(((z - a) * ab.conjugate()).real / np.maximum(np.abs(ab) ** 2, 1e-300), 0.0, 1.0)
    return np.asarray(np.abs(z - a - t * ab))


def is_simple(poly: np.ndarray, *, tol: float = 1e-9) -> bool:
    """Whether the closed polygon (k,) complex has no two non-adjacent sides that cross or touch (come within
    ``tol`` m of each other), and no side meeting its neighbour's other end."""
    a, b = poly, np.roll(poly, -1)
    k = len(poly)
    cross = _segments_cross(a[:, None], b[:, None], a[None, :], b[None, :])
    # two segments that do not cross are as near as the nearest of their ends is to the other segment
    near = np.minimum(
        np.minimum(_point_segment_distance(a[:, None], a[None, :], b[None, :]),
                   _point_segment_distance(b[:, None], a[None, :], b[None, :])),
        np.minimum(_point_segment_distance(a[None, :], a[:, None], b[:, None]),
                   _point_segment_distance(b[None, :], a[:, None], b[:, None])),
    )
    i, j = np.meshgrid(np.arange(k), np.arange(k), indexing="ij")
    adjacent = (np.abs(i - j) <= 1) | (np.abs(i - j) == k - 1)
    touching = (cross | (near <= tol)) & ~adjacent
    return not bool(touching.any()) and len(np.unique(np.round(poly, 12))) == k


@dataclass(frozen=True, eq=False)
class _Ring:
    """A closed polygon's sides a → b, (k,) complex each, with what the distance and inside tests reuse."""

    a: np.ndarray
    ab: np.ndarray  # b − a
    inv_len2: np.ndarray  # 1 / |b − a|²
    slope: np.ndarray  # dx/dy of each side (inf for a horizontal one; such a side never straddles)

    @staticmethod
    def of(poly: np.ndarray) -> _Ring:
        ab = np.roll(poly, -1) - poly
        with np.errstate(divide="ignore", invalid="ignore"):
            return _Ring(poly, ab, 1.0 / (ab.real**2 + ab.imag**2), ab.real / ab.imag)

    def distance(self, z: np.ndarray) -> np.ndarray:
        """Distance (...) m from the points ``z`` (...) complex to the nearest side."""
        zz = np.asarray(z)[..., None] - self.a
        t = np.clip((zz * self.ab.conjugate()).real * self.inv_len2, 0.0, 1.0)
        return np.asarray(np.abs(zz - t * self.ab).min(axis=-1))

    def contains(self, z: np.ndarray) -> np.ndarray:
        """Even-odd point-in-polygon test of the points ``z`` (...) complex."""
        zz = np.asarray(z)[..., None]
        a = self.a
        straddles = (a.imag > zz.imag) != (a.imag + self.ab.imag > zz.imag)
        with np.errstate(invalid="ignore"):
            x_cross = a.real + (zz.imag - a.imag) * self.slope
        return np.asarray((straddles & (zz.real < x_cross)).sum(axis=-1) % 2 == 1)


def inside(poly: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Even-odd point-in-polygon test of the points ``z`` (...) complex against ``poly`` (k,) complex."""
    return _Ring.of(poly).contains(z)


@dataclass(frozen=True, eq=False)
class ArenaGeometry:
    """The arena as polygons, with distances to its wall faces.

    Attributes
    ----------
    shape : str
        The config's shape: square, rectangle, circle or polygon.
    boundary : (B,) complex128, metres
        Inner face of the outer wall, counter-clockwise.
    holes : tuple of (k,) complex128, metres
        Footprints of the inner walls and obstacles, counter-clockwise.
    walls : tuple of (m,) complex128, metres
        The walls of the border score: polylines (closed where first = last).
    clearance_m : float
        The robot's half-width: the nearest its centre comes to a wall face (m).
    fit_m : float
        The clearance a start position needs so the robot fits there whatever its heading: its half-length (m).
    """

    shape: str
    boundary: np.ndarray
    holes: tuple[np.ndarray, ...]
    walls: tuple[np.ndarray, ...]
    clearance_m: float
    fit_m: float

    @staticmethod
    def of(config: EnvConfig) -> ArenaGeometry:
        """The geometry of ``config.arena`` for ``config.robot``; checked, and built once per config."""
        return _geometry(config.arena, config.robot.half_width_m, config.robot.half_length_m,
                         config.start_region, config.start_half_width_m)

    @functools.cached_property
    def faces(self) -> tuple[np.ndarray, np.ndarray]:
        """Every wall face as segments a → b, (S,) complex each: the boundary's sides, then the holes'."""
        rings = (self.boundary, *self.holes)
        a = np.concatenate(rings)
        b = np.concatenate([np.roll(r, -1) for r in rings])
        return a, b

    @functools.cached_property
    def normals(self) -> np.ndarray:
        """Unit normal (S,) complex of each face, pointing to the free side (left of a counter-clockwise
        boundary, right of a counter-clockwise hole)."""
        a, b = self.faces
        left = 1j * (b - a) / np.abs(b - a)
        sign = np.concatenate([np.ones(len(self.boundary))] + [-np.ones(len(h)) for h in self.holes])
        return left * sign

    @property
    def extent(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """((xmin, xmax), (ymin, ymax)) of the boundary (m)."""
        b = self.boundary
        return (float(b.real.min()), float(b.real.max())), (float(b.imag.min()), float(b.imag.max()))

    def in_free_area(self, z: np.ndarray) -> np.ndarray:
        """Whether the points ``z`` (...) complex, m, are inside the boundary and outside every hole."""
        free = self._rings[0].contains(z)
        for ring in self._rings[1:]:
            free &= ~ring.contains(z)
        return free

    def nearest_face(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distance (...) m from the points ``z`` (...) complex to the nearest wall face, and that face's nearest
        point (...) complex."""
        a, b = self.faces
        zz = np.asarray(z)[..., None]
        ab = b - a
        t = np.clip(((zz - a) * ab.conjugate()).real / (ab.real**2 + ab.imag**2), 0.0, 1.0)
        q = a + t * ab
        d = np.abs(zz - q)
        k = np.argmin(d, axis=-1)[..., None]
        return np.take_along_axis(d, k, -1)[..., 0], np.take_along_axis(q, k, -1)[..., 0]

    def _nearest_index(self, z: np.ndarray) -> np.ndarray:
        a, b = self.faces
        zz = np.asarray(z)[..., None]
        ab = b - a
        t = np.clip(((zz - a) * ab.conjugate()).real / (ab.real**2 + ab.imag**2), 0.0, 1.0)
        return np.argmin(np.abs(zz - a - t * ab), axis=-1)

    @functools.cached_property
    def _convex(self) -> bool:
        b = self.boundary
        turn = ((b - np.roll(b, 1)).conjugate() * (np.roll(b, -1) - b)).imag
        return bool((turn >= -1e-12).all())

    @functools.cached_property
    def _sides(self) -> tuple[np.ndarray, np.ndarray]:
        """A point (B,) and the inward unit normal (B,) of each side of the boundary."""
        b = self.boundary
        return b, 1j * (np.roll(b, -1) - b) / np.abs(np.roll(b, -1) - b)

    @functools.cached_property
    def _rings(self) -> list[_Ring]:
        """The boundary's and every hole's sides, prepared once."""
        return [_Ring.of(r) for r in (self.boundary, *self.holes)]

    @functools.cached_property
    def _hole_circles(self) -> list[tuple[complex, float]]:
        """A circle (centre, radius) around each hole, to skip the holes that are far from a point."""
        return [(complex(h.mean()), float(np.abs(h - h.mean()).max())) for h in self.holes]

    def clearance(self, z: np.ndarray) -> np.ndarray:
        """Signed distance (...) m from the points ``z`` (...) complex to the nearest wall face: positive in the
        free area, negative inside a wall or an obstacle or outside the arena (beyond a convex boundary, minus
        the distance to the line of the side farthest crossed: a lower bound of the distance)."""
        z = np.asarray(z)
        if z.size > _BLOCK:  # in blocks, so that the (points, sides) temporaries stay small
            flat = z.ravel()
            return np.concatenate([self.clearance(flat[i : i + _BLOCK]) for i in range(0, flat.size, _BLOCK)]).reshape(z.shape)
        if self._convex:
            # Inside a convex polygon the nearest boundary point lies square to a side: the distance is the least
            # distance to the sides' lines (outside, it is that of the farthest-crossed line, a lower bound).
            a, n = self._sides
            signed = ((z[..., None] - a) * n.conjugate()).real.min(axis=-1)
            d, free = np.abs(signed), signed >= 0
        else:
            outer = self._rings[0]
            d, free = outer.distance(z), outer.contains(z)
        for ring, (centre, radius) in zip(self._rings[1:], self._hole_circles, strict=True):
            # only points nearer the hole's circle than to every face so far can be nearer the hole (or in it)
            cand = np.abs(z - centre) - radius < d
            if cand.any():
                zc = z[cand]
                d[cand] = np.minimum(d[cand], ring.distance(zc))
                free[cand] &= ~ring.contains(zc)
        return np.where(free, d, -d)

    @functools.cached_property
    def _coarse(self) -> tuple[np.ndarray, float, complex]:
        """Clearance (ny, nx) m at the nodes of a grid of spacing h over the bounding box, h, and its origin."""
        (x0, x1), (y0, y1) = self.extent
        h = max(x1 - x0, y1 - y0) / 128
        xs, ys = np.arange(x0, x1 + h, h), np.arange(y0, y1 + h, h)
        return self.clearance(xs[None, :] + 1j * ys[:, None]), h, complex(x0, y0)

    @functools.cached_property
    def _table(self) -> tuple[np.ndarray, float, complex]:
        """Clearance (ny, nx) m at the nodes of a grid of at most 512 nodes a side over the bounding box (and one
        spacing beyond it), its spacing h and its origin: what :meth:`table_clearance` interpolates."""
        (x0, x1), (y0, y1) = self.extent
        h = max(x1 - x0, y1 - y0) / (_TABLE - 3)
        xs, ys = np.arange(x0 - h, x1 + 1.5 * h, h), np.arange(y0 - h, y1 + 1.5 * h, h)
        rows = [self.clearance(xs[None, :] + 1j * ys[i : i + 16, None]) for i in range(0, len(ys), 16)]
        return np.concatenate(rows), h, complex(x0 - h, y0 - h)

    def table_clearance(self, z: np.ndarray) -> np.ndarray:
        """:meth:`clearance` of the points ``z`` (...) complex, bilinearly interpolated in a table of the exact
        values (spacing 1.3 cm in the 6.4 m square), a fixed cost per point whatever the number of obstacles.

        The policy decides with it: its choices need the distance to about a centimetre, not exactly, and in the
        physics backend (one robot a process) the exact distance to every face cost a third of the run time with
        four obstacles. Beyond the table the value at its edge is used (negative: outside the arena).
        """
        grid, h, origin = self._table
        ny, nx = grid.shape
        w = (np.asarray(z) - origin) / h
        fx = np.clip(w.real, 0.0, nx - 1.0)
        fy = np.clip(w.imag, 0.0, ny - 1.0)
        ix = np.minimum(fx.astype(np.intp), nx - 2)
        iy = np.minimum(fy.astype(np.intp), ny - 2)
        fx -= ix
        fy -= iy
        top = grid[iy, ix] * (1 - fx) + grid[iy, ix + 1] * fx
        bottom = grid[iy + 1, ix] * (1 - fx) + grid[iy + 1, ix + 1] * fx
        return np.asarray(top * (1 - fy) + bottom * fy)

    def clearance_below(self, z: np.ndarray, level: float) -> np.ndarray:
        """:meth:`clearance` of the points ``z`` (n,) complex where it may be below ``level`` m, +inf elsewhere.

        The clearance is 1-Lipschitz, so a point within h/√2 of a grid node whose clearance exceeds
        ``level`` + h/√2 is certainly farther than ``level`` from every face; only the others are measured. This
        keeps the kinematic backend's cost near the plain square's where most robots are far from every wall.
        """
        grid, h, origin = self._coarse
        ny, nx = grid.shape
        w = (np.asarray(z) - origin) / h
        ix = np.clip(np.rint(w.real).astype(np.intp), 0, nx - 1)
        iy = np.clip(np.rint(w.imag).astype(np.intp), 0, ny - 1)
        outside_grid = (w.real < -0.5) | (w.real > nx - 0.5) | (w.imag < -0.5) | (w.imag > ny - 0.5)
        near = (grid[iy, ix] <= level + h * 0.7072) | outside_grid
        out = np.full(np.shape(z), np.inf)
        if near.any():
            out[near] = self.clearance(np.asarray(z)[near])
        return out

    def push_out(self, z: np.ndarray, margin: float, *, previous: np.ndarray | None = None,
                 rounds: int = 8) -> np.ndarray:
        """The points ``z`` (n,) complex, each moved the least way to at least ``margin`` m from every face.

        A robot pressed against a wall slides along it: the part of its step into the wall is undone, one face
        at a time, which a right-angled corner settles in two rounds. A point that ``rounds`` rounds do not settle
        (deep in a corner sharper than 90°) goes back to ``previous`` (n,) complex, where it was before the step:
        the robot stops there rather than enter the wall. The caller's steps must be shorter than ``margin``
        from points at least ``margin`` from every face, or a step could reach past a thin wall's middle
        (``EnvConfig`` checks it for the config's speed).
        """
        z = np.array(z, dtype=np.complex128)
        near = np.flatnonzero(self.clearance_below(z, margin) < margin)
        if near.size == 0:
            return z
        moved = self._push_out(z[near], margin, rounds)
        if previous is not None:
            stuck = self.clearance(moved) < margin - 1e-9
            if stuck.any():
                moved[stuck] = np.asarray(previous)[near[stuck]]
        z[near] = moved
        return z

    def _push_out(self, z: np.ndarray, margin: float, rounds: int) -> np.ndarray:
        for _ in range(rounds):
            d, q = self.nearest_face(z)
            free = self.in_free_area(z)
            bad = ~free | (d < margin - 1e-12)
            if not bad.any():
                break
            zb, qb, fb = z[bad], q[bad], free[bad]
            away = zb - qb
            norm = np.abs(away)
            direction = np.where(fb, away, -away) / np.where(norm > 0, norm, 1)  # from inside a wall, go back
            on_face = norm <= 1e-12
            if on_face.any():  # exactly on a face: step off it along the face's free-side normal
                direction[on_face] = self.normals[self._nearest_index(zb[on_face])]
            z[bad] = qb + direction * margin
        return z

    def sample_free(self, rng: np.random.Generator, n: int, *, box: tuple[tuple[float, float], tuple[float, float]],
                    min_clearance: float) -> np.ndarray:
        """``n`` points (n, 2) m uniform over the part of ``box`` at least ``min_clearance`` m inside the free
        area, by rejection from uniform draws in ``box`` (batches from ``rng``, so the same seed gives the same
        points)."""
        (x0, x1), (y0, y1) = box
        out: list[np.ndarray] = []
        got = drawn = 0
        while got < n:
            if drawn > 100 * n + 10**6:  # the checks leave room for starts, but only just: say so, do not spin
                raise ConfigError(f"start region: {drawn:,} draws gave {got} of {n} start positions {min_clearance:.3f} "
                                  "m from every wall; make the start region larger (start_region=free)")
            m = max(64, 2 * (n - got))
            drawn += m
            p = rng.uniform((x0, y0), (x1, y1), size=(m, 2))
            ok = p[self.clearance(p[:, 0] + 1j * p[:, 1]) >= min_clearance]
            out.append(ok[: n - got])
            got += len(out[-1])
        return np.concatenate(out) if out else np.zeros((0, 2))

    def to_json(self) -> dict:
        """The ``geometry`` block of datasets/FORMAT.md, "Arena geometry" (lists of [x, y] in metres)."""

        def pts(z: np.ndarray) -> list[list[float]]:
            return [[round(float(p.real), 9), round(float(p.imag), 9)] for p in z]

        (x0, x1), (y0, y1) = self.extent
        return {
            "version": 1,
            "shape": self.shape,
            "extent_m": [[x0, x1], [y0, y1]],
            "boundary_m": pts(self.boundary),
            "holes_m": [pts(h) for h in self.holes],
            "walls_m": [pts(w) for w in self.walls],
            "clearance_m": self.clearance_m,
        }


def boundary_of(arena: ArenaConfig) -> np.ndarray:
    """The outer boundary (B,) complex, m, counter-clockwise, of ``arena``; ConfigError for a bad polygon."""
    if arena.shape in ("square", "rectangle"):
        (x0, x1), (y0, y1) = arena.extent
        return np.array([x0 + 1j * y0, x1 + 1j * y0, x1 + 1j * y1, x0 + 1j * y1])
    if arena.shape == "circle":
        return _ring(0j, arena.side_m / 2, arena.circle_segments, 0.0)
    poly = np.array([complex(x, y) for x, y in arena.vertices])
    if not is_simple(poly):
        raise ConfigError(f"arena.vertices: expected a simple polygon (no side crossing or touching another, no "
                          f"repeated vertex), got {[list(v) for v in arena.vertices]}")
    area = signed_area(poly)
    if abs(area) < 1e-9:
        raise ConfigError("arena.vertices: expected a polygon with an area, got one of area 0")
    return poly if area > 0 else poly[::-1]


def obstacle_footprint(item: ObstacleConfig) -> np.ndarray:
    """The footprint (k,) complex, m, counter-clockwise, of a box or a cylinder."""
    c = complex(*item.centre)
    if item.kind == "cylinder":
        return _ring(c, item.radius_m, CYLINDER_SEGMENTS, 0.0)
    return _rectangle(c, item.size_m[0], item.size_m[1], item.yaw_rad)


def wall_footprint(item: InnerWallConfig) -> np.ndarray:
    """The footprint (4,) complex, m, counter-clockwise, of an inner wall."""
    a, b = complex(*item.start), complex(*item.end)
    return _rectangle((a + b) / 2, abs(b - a), item.thickness_m, math.atan2((b - a).imag, (b - a).real))


def _walls(arena: ArenaConfig, boundary: np.ndarray, holes: list[np.ndarray]) -> tuple[np.ndarray, ...]:
    """Walls for the border score: each side of a polygon, a circle's four quarter-arcs, each hole's outline."""
    if arena.shape == "circle":
        n = len(boundary)
        r = arena.side_m / 2
        quarters = []
        for q in range(4):  # vertex k sits at angle (2k + 1)π/n; quarter q runs between the axis points
            ks = np.arange(q * n // 4, (q + 1) * n // 4)
            pts = [r * np.exp(0.5j * math.pi * q), *boundary[ks], r * np.exp(0.5j * math.pi * (q + 1))]
            quarters.append(np.array(pts))
        outer = quarters
    else:
        outer = [np.array([boundary[i], boundary[(i + 1) % len(boundary)]]) for i in range(len(boundary))]
    return (*outer, *(np.append(h, h[0]) for h in holes))


@functools.lru_cache(maxsize=64)
def polygons_of(arena: ArenaConfig) -> tuple[np.ndarray, tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """The boundary, holes and walls of ``arena`` (complex arrays, m); ConfigError for a hole outside it."""
    boundary = boundary_of(arena)
    holes = [wall_footprint(w) for w in arena.walls] + [obstacle_footprint(o) for o in arena.obstacles]
    names = [f"arena.walls[{i}]" for i in range(len(arena.walls))]
    names += [f"arena.obstacles[{i}]" for i in range(len(arena.obstacles))]
    b0, b1 = boundary, np.roll(boundary, -1)
    for name, hole in zip(names, holes, strict=True):
        h0, h1 = hole, np.roll(hole, -1)
        crosses = _segments_cross(h0[:, None], h1[:, None], b0[None, :], b1[None, :]).any()
        # a hole may touch the outer wall (an inner wall built against it), not reach past it
        out = ~inside(boundary, hole) & (_Ring.of(boundary).distance(hole) > 1e-9)
        if crosses or out.any():
            p = hole[np.argmax(out)] if out.any() else hole[0]
            raise ConfigError(f"{name}: expected it wholly inside the {arena.shape} arena, got a corner at "
                              f"[{p.real:.3f}, {p.imag:.3f}] m outside it (or crossing its wall); move or shrink it")
    return boundary, tuple(holes), _walls(arena, boundary, holes)


@functools.lru_cache(maxsize=64)
def walls_of(arena: ArenaConfig) -> ArenaGeometry:
    """The geometry of ``arena`` alone (no robot: clearance and fit 0), built once per arena, so that its
    tables (:meth:`ArenaGeometry.table_clearance`) are made once per process."""
    return ArenaGeometry(arena.shape, *polygons_of(arena), 0.0, 0.0)


@functools.lru_cache(maxsize=64)
def _geometry(arena: ArenaConfig, half_width: float, half_length: float, start_region: str,
              start_half_width: float) -> ArenaGeometry:
    geometry = ArenaGeometry(arena.shape, *polygons_of(arena), half_width, half_length)
    (x0, x1), (y0, y1) = geometry.extent
    gx, gy = np.meshgrid(np.linspace(x0, x1, _FIT_GRID), np.linspace(y0, y1, _FIT_GRID))
    grid = gx + 1j * gy
    room = geometry.clearance(grid)
    if room.max() < half_length:
        raise ConfigError(f"arena: too small for the robot: its roomiest point is {max(room.max(), 0):.3f} m from a "
                          f"wall, and the Husky needs {half_length:.3f} m (its half-length) to stand there at any "
                          "heading; make the arena larger or the obstacles smaller")
    if start_region == "centre":
        w = start_half_width
        in_box = (np.abs(grid.real) <= w) & (np.abs(grid.imag) <= w)
        if not (in_box & (room >= half_length)).any():
            raise ConfigError(f"start region: the central {2 * w:g} m square has no free space where the robot fits "
                              f"({half_length:.3f} m from every wall); set start_region=free or a larger "
                              "start_half_width_m")
    return geometry


def start_box(config: EnvConfig) -> tuple[tuple[float, float], tuple[float, float]]:
    """The box ((xmin, xmax), (ymin, ymax)) m that start positions are drawn in, before the free-area test."""
    (x0, x1), (y0, y1) = config.arena.extent
    if config.start_region == "free":
        return (x0, x1), (y0, y1)
    w = config.start_half_width_m
    return (max(x0, -w), min(x1, w)), (max(y0, -w), min(y1, w))
