"""Small raster images drawn with numpy alone (trajgen does not depend on matplotlib)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from trajgen.config import EnvConfig


def top_down_image(config: EnvConfig, position: np.ndarray | Sequence[float], heading: float, *, size: int = 320) -> np.ndarray:
    """A top-down RGB image (size, size, 3) uint8 of the arena with the robot as a square and a heading tick."""
    img = np.full((size, size, 3), 235, dtype=np.uint8)
    border = max(2, size // 60)
    img[:border], img[-border:], img[:, :border], img[:, -border:] = 120, 120, 120, 120
    half = config.arena.half_m

    def to_px(x: float, y: float) -> tuple[int, int]:  # image rows grow downwards, world y upwards
        col = int(np.clip((x + half) / (2 * half) * (size - 1), 0, size - 1))
        row = int(np.clip((half - y) / (2 * half) * (size - 1), 0, size - 1))
        return row, col

    x, y = float(position[0]), float(position[1])
    r, c = to_px(x, y)
    body = max(2, int(config.robot.half_width_m / (2 * half) * size))
    img[max(0, r - body) : r + body + 1, max(0, c - body) : c + body + 1] = (200, 160, 0)
    for s in np.linspace(0, config.robot.half_length_m * 1.5, 20):
        rr, cc = to_px(x + s * np.cos(heading), y + s * np.sin(heading))
        img[rr, cc] = (0, 0, 0)
    return img
