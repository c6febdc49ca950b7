"""Small raster images drawn with numpy alone (trajgen does not depend on matplotlib), and a PNG writer."""

from __future__ import annotations

import struct
import zlib
from collections.abc import Sequence

import numpy as np

from trajgen.arena import polygons_of
from trajgen.config import ArenaConfig, EnvConfig

_FLOOR, _WALL, _HOLE = (235, 235, 235), (120, 120, 120), (150, 130, 120)


class Canvas:
    """An RGB image (size, size, 3) uint8 showing the arena's bounding box plus its walls, world y up."""

    def __init__(self, arena: ArenaConfig, size: int = 320):
        (x0, x1), (y0, y1) = arena.extent
        pad = arena.wall_thickness_m
        half = max(x1 - x0, y1 - y0) / 2 + pad
        self.mid = complex((x0 + x1) / 2, (y0 + y1) / 2)
        self.scale = (size - 1) / (2 * half)  # pixels per metre
        self.half, self.size = half, size
        self.img = np.full((size, size, 3), 255, dtype=np.uint8)
        boundary, holes, _ = polygons_of(arena)
        self._fill(boundary, _FLOOR)
        for hole in holes:
            self._fill(hole, _HOLE)
        line = max(1, size // 120)
        for ring in (boundary, *holes):
            self.polyline(np.append(ring, ring[0]), _WALL, width=line)

    def to_px(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rows and columns (float) of the points ``z`` (...) complex, m (image rows grow downwards)."""
        w = (np.asarray(z) - self.mid) * self.scale
        return (self.size - 1) / 2 - w.imag, (self.size - 1) / 2 + w.real

    def _fill(self, ring: np.ndarray, colour: tuple[int, int, int]) -> None:
        from trajgen.arena import inside

        r, c = np.mgrid[0 : self.size, 0 : self.size]
        world = self.mid + ((c - (self.size - 1) / 2) - 1j * (r - (self.size - 1) / 2)) / self.scale
        self.img[inside(ring, world)] = colour

    def polyline(self, z: np.ndarray, colour: tuple[int, int, int], *, width: int = 1) -> None:
        """Draw the polyline through the points ``z`` (k,) complex, m, ``width`` pixels wide."""
        z = np.asarray(z)
        if len(z) < 2:
            return
        seg = np.abs(np.diff(z)) * self.scale
        n = np.maximum(2, np.ceil(seg).astype(int) + 1)
        pts = np.concatenate([a + (b - a) * np.linspace(0, 1, k) for a, b, k in zip(z[:-1], z[1:], n, strict=True)])
        self.dots(pts, colour, radius=width // 2)

    def dots(self, z: np.ndarray, colour: tuple[int, int, int], *, radius: int = 0) -> None:
        """Paint the pixels within ``radius`` of the points ``z`` (k,) complex, m."""
        r, c = self.to_px(np.asarray(z).ravel())
        r, c = np.rint(r).astype(int), np.rint(c).astype(int)
        for dr in range(-radius, radius + 1):
            for dc in range(-radius, radius + 1):
                rr, cc = r + dr, c + dc
                ok = (rr >= 0) & (rr < self.size) & (cc >= 0) & (cc < self.size)
                self.img[rr[ok], cc[ok]] = colour


def top_down_image(config: EnvConfig, position: np.ndarray | Sequence[float], heading: float, *, size: int = 320) -> np.ndarray:
    """A top-down RGB image (size, size, 3) uint8 of the arena with the robot as a square and a heading tick."""
    canvas = Canvas(config.arena, size)
    z = complex(float(position[0]), float(position[1]))
    body = max(2, int(config.robot.half_width_m * canvas.scale))
    canvas.dots(np.array([z]), (200, 160, 0), radius=body)
    tick = z + np.linspace(0, config.robot.half_length_m * 1.5, 20) * np.exp(1j * heading)
    canvas.dots(tick, (0, 0, 0))
    return canvas.img


def trajectories_image(arena: ArenaConfig, paths: Sequence[np.ndarray], *, size: int = 480) -> np.ndarray:
    """The arena from above with ``paths``, each (T, 2) m, drawn in turn in a few colours: (size, size, 3) uint8."""
    canvas = Canvas(arena, size)
    colours = [(31, 119, 180), (214, 39, 40), (44, 160, 44), (148, 103, 189), (255, 127, 14), (23, 190, 207)]
    for i, p in enumerate(paths):
        p = np.asarray(p, dtype=np.float64)
        canvas.polyline(p[:, 0] + 1j * p[:, 1], colours[i % len(colours)])
    return canvas.img


def png_bytes(img: np.ndarray) -> bytes:
    """The RGB image (h, w, 3) uint8 as the bytes of an 8-bit PNG (zlib, no filter)."""
    h, w, _ = img.shape
    raw = b"".join(b"\x00" + img[i].tobytes() for i in range(h))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    return png + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")
