"""The ``kinematic`` backend: a vectorised unicycle with no physics, for fast ablations.

Each control step turns the robot at exactly the commanded yaw rate and moves it along the chord of the arc at
the commanded forward speed. Walls are hard limits on the robot centre: a step that would leave the reachable
region is clipped to it (in the square; elsewhere the centre is moved back to half a body width from the face
it would cross, see :meth:`~trajgen.arena.ArenaGeometry.push_out`) (there is no bounce, slip, inertia or actuator lag; that is the point of the ablation).
"""

from __future__ import annotations

import numpy as np

from trajgen.arena import ArenaGeometry
from trajgen.config import EnvConfig
from trajgen.plots import top_down_image


class KinematicHusky:
    """``n`` independent unicycles in the arena, stepped together (a :class:`~trajgen.backends.Backend`).

    Parameters
    ----------
    config : EnvConfig
        Arena, robot (speed, half-width) and control period.
    n : int
        Number of robots stepped at once.
    """

    def __init__(self, config: EnvConfig, n: int = 1):
        self.config = config
        self.n = n
        # The centre of a robot sliding along a wall stays half a body width away from it.
        self.limit_m = config.arena.half_m - config.robot.half_width_m
        # Any arena but the plain square: the centre keeps half a body width from every face (trajgen.arena).
        self.geometry = None if config.arena.is_plain_square else ArenaGeometry.of(config)
        self.pos = np.zeros((n, 2))
        self.hd = np.zeros(n)

    def reset(self, pos: np.ndarray, hd: np.ndarray) -> None:
        """Place the robots at ``pos`` (n, 2) m with headings ``hd`` (n,) rad."""
        self.pos = np.array(pos, dtype=np.float64).reshape(self.n, 2)
        self.hd = np.array(hd, dtype=np.float64).reshape(self.n)

    def step(self, v_cmd: float, omega_cmd: np.ndarray) -> None:
        """Advance one control period with forward speed ``v_cmd`` (m/s) and yaw rates ``omega_cmd`` (n,) rad/s."""
        dt = self.config.dt_s
        turn = np.asarray(omega_cmd, dtype=np.float64) * dt
        # Exact arc: chord length 2·(v/ω)·sin(ω·dt/2), along the mid-step heading; np.sinc handles ω = 0.
        chord = v_cmd * dt * np.sinc(turn / (2 * np.pi))
        mid = self.hd + turn / 2
        before = self.pos[:, 0] + 1j * self.pos[:, 1]
        self.pos[:, 0] += chord * np.cos(mid)
        self.pos[:, 1] += chord * np.sin(mid)
        if self.geometry is None:
            np.clip(self.pos, -self.limit_m, self.limit_m, out=self.pos)
        else:
            z = self.geometry.push_out(self.pos[:, 0] + 1j * self.pos[:, 1], self.config.robot.half_width_m,
                                       previous=before)
            self.pos[:, 0], self.pos[:, 1] = z.real, z.imag
        self.hd = self.hd + turn  # left unwrapped: wrapping every step costs more than the whole update

    def poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Current positions (n, 2) m and headings (n,) rad (not wrapped; add 2πk freely)."""
        return self.pos.copy(), self.hd.copy()

    def wall_contacts(self) -> None:
        """None: the walls are limits on the robot centre here, not bodies that the robot touches."""
        return None

    def render_top_down(self, size: int = 320) -> np.ndarray:
        """The first robot in the arena, drawn with numpy (:func:`~trajgen.plots.top_down_image`)."""
        return top_down_image(self.config, self.pos[0], float(self.hd[0]), size=size)

    def close(self) -> None:
        pass
