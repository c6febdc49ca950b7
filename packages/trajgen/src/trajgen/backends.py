"""The interface every backend offers the recorder and the env (:class:`Backend`), and the factory of backends.

Two backends implement it: the vectorised :class:`~trajgen.kinematic.KinematicHusky` (``n`` robots at once) and
:class:`PhysicsBatch`, which adapts the one-robot pybullet world :class:`~trajgen.physics.PhysicsHusky`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from trajgen.config import EnvConfig
from trajgen.kinematic import KinematicHusky

if TYPE_CHECKING:  # the module imports pybullet; make_backend imports it only for the physics backend
    from trajgen.physics import PhysicsHusky


@runtime_checkable
class Backend(Protocol):
    """``n`` robots in the arena, stepped together one control period at a time (arrays have n rows)."""

    def reset(self, pos: np.ndarray, hd: np.ndarray) -> None:
        """Place the robots at ``pos`` (n, 2) m with headings ``hd`` (n,) rad, at rest."""
        ...

    def step(self, v_cmd: float, omega_cmd: np.ndarray) -> None:
        """Hold forward speed ``v_cmd`` (m/s) and yaw rates ``omega_cmd`` (n,) rad/s for one control period."""
        ...

    def poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Ground-truth positions (n, 2) m and headings (n,) rad (not necessarily wrapped)."""
        ...

    def wall_contacts(self) -> int | None:
        """Contact points between the (first) robot and the walls now; None where walls are not bodies."""
        ...

    def render_top_down(self, size: int = 320) -> np.ndarray:
        """An RGB image (size, size, 3) uint8 of the arena and the (first) robot, seen from above."""
        ...

    def close(self) -> None:
        """Release what the backend holds (a pybullet client); it is not used afterwards."""
        ...


class PhysicsBatch:
    """Adapts a one-robot :class:`~trajgen.physics.PhysicsHusky` to the :class:`Backend` interface (n = 1)."""

    def __init__(self, husky: PhysicsHusky):
        self.husky = husky

    def reset(self, pos: np.ndarray, hd: np.ndarray) -> None:
        pos = np.asarray(pos).reshape(-1, 2)
        if len(pos) != 1:
            raise ValueError(f"the physics backend steps one robot at a time; got {len(pos)} start poses")
        self.husky.reset(float(pos[0, 0]), float(pos[0, 1]), float(np.asarray(hd).reshape(-1)[0]))

    def step(self, v_cmd: float, omega_cmd: np.ndarray) -> None:
        self.husky.step(v_cmd, float(np.asarray(omega_cmd).reshape(-1)[0]))

    def poses(self) -> tuple[np.ndarray, np.ndarray]:
        x, y, yaw = self.husky.pose()
        return np.array([[x, y]]), np.array([yaw])

    def wall_contacts(self) -> int:
        return self.husky.wall_contacts()

    def render_top_down(self, size: int = 320) -> np.ndarray:
        return self.husky.render_top_down(size, size)

    def close(self) -> None:
        self.husky.close()


def make_backend(config: EnvConfig, n: int = 1, *, gui: bool = False) -> Backend:
    """A backend for ``config.backend``: ``KinematicHusky(n)`` or a one-robot physics world (GUI on request)."""
    if config.backend == "kinematic":
        return KinematicHusky(config, n)
    from trajgen.physics import PhysicsHusky  # imports pybullet, which takes a while: only when asked for

    return PhysicsBatch(PhysicsHusky(config, gui=gui))
