"""The pybullet world: a flat floor, the arena's walls and obstacles, and a skid-steered Clearpath Husky.

One :class:`PhysicsHusky` owns one pybullet client (DIRECT, or GUI on request), so several can live in one
process and each worker process creates its own (pybullet clients cannot cross process boundaries).
"""

from __future__ import annotations

import contextlib
import functools
import math
import os
import sys
from collections.abc import Iterator

import numpy as np

from trajgen.config import EnvConfig

#: Wheel joints of ``pybullet_data/husky/husky.urdf``, resolved by name (indices change with merged links).
LEFT_WHEELS = ("front_left_wheel", "rear_left_wheel")
RIGHT_WHEELS = ("front_right_wheel", "rear_right_wheel")

_SETTLE_S = 1.0  # time the robot is left to settle on its wheels when the world is built (s)


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence C-level stdout: pybullet prints a warning per inertia-less URDF link on every load."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, ValueError, OSError):  # captured stdout without a file descriptor
        yield
        return
    sys.stdout.flush()
    saved = os.dup(fd)
    with open(os.devnull, "w") as devnull:
        os.dup2(devnull.fileno(), fd)
    try:
        yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)


with _quiet_stdout():  # pybullet prints its build time on import
    import pybullet
    import pybullet_data
    from pybullet_utils.bullet_client import BulletClient


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation by ``yaw`` radians about +z."""
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


class PhysicsHusky:
    """A Husky in a walled square, stepped by pybullet.

    Parameters
    ----------
    config : EnvConfig
        Arena, robot, physics and control-period settings.
    gui : bool
        Open pybullet's GUI instead of the headless DIRECT mode.

    Notes
    -----
    The robot is dropped once when the world is built and left to settle for 1 s; that settled state is saved,
    and every :meth:`reset` restores it before moving the base, which keeps episodes bit-for-bit reproducible
    (pybullet is deterministic for identical command sequences on one machine and build).
    """

    def __init__(self, config: EnvConfig, *, gui: bool = False):
        self.config = config
        with _quiet_stdout():  # the C client prints its argv on connect
            self.client = BulletClient(connection_mode=pybullet.GUI if gui else pybullet.DIRECT)
        c = self.client
        c.setAdditionalSearchPath(pybullet_data.getDataPath())
        c.setGravity(0, 0, -config.physics.gravity_mps2)
        c.setPhysicsEngineParameter(
            fixedTimeStep=config.physics.timestep_s,
            numSolverIterations=config.physics.solver_iterations,
            deterministicOverlappingPairs=1,
        )
        with _quiet_stdout():
            self.floor = c.loadURDF("plane.urdf")
            flags = pybullet.URDF_MERGE_FIXED_LINKS if config.physics.merge_fixed_links else 0
            self.robot = c.loadURDF("husky/husky.urdf", [*self._rest_point(), 0.2], flags=flags)
        self.walls = self._build_walls()
        names = {c.getJointInfo(self.robot, j)[1].decode(): j for j in range(c.getNumJoints(self.robot))}
        missing = [n for n in LEFT_WHEELS + RIGHT_WHEELS if n not in names]
        if missing:
            raise RuntimeError(f"husky.urdf has no joint(s) {missing}; found {sorted(names)}")
        self.wheels = [names[n] for n in LEFT_WHEELS + RIGHT_WHEELS]
        # The hot loop calls pybullet directly: BulletClient's per-call attribute lookup costs ~7 % of a step.
        cid = c._client
        self._step_sim = functools.partial(pybullet.stepSimulation, physicsClientId=cid)
        self._base_velocity = functools.partial(pybullet.getBaseVelocity, self.robot, physicsClientId=cid)
        self._motors = functools.partial(
            pybullet.setJointMotorControlArray, self.robot, self.wheels, pybullet.VELOCITY_CONTROL, physicsClientId=cid
        )
        # Sleeping bodies are not restored by restoreState, which would break determinism.
        c.changeDynamics(self.robot, -1, activationState=pybullet.ACTIVATION_STATE_DISABLE_SLEEPING)
        self._yaw_integral = 0.0
        self._drive(0.0, 0.0)
        for _ in range(max(1, round(_SETTLE_S / config.physics.timestep_s))):
            c.stepSimulation()
        pos, orn = c.getBasePositionAndOrientation(self.robot)
        self._rest_z = pos[2]
        self._settled = c.saveState()

    def _build_walls(self) -> list[int]:
        a = self.config.arena
        if not a.is_plain_square:
            return self._build_arena()
        c = self.client
        h, t, half = a.wall_height_m / 2, a.wall_thickness_m / 2, a.half_m
        long_half = half + a.wall_thickness_m
        walls = []
        for cx, cy, hx, hy in (
            (half + t, 0.0, t, long_half),
            (-half - t, 0.0, t, long_half),
            (0.0, half + t, long_half, t),
            (0.0, -half - t, long_half, t),
        ):
            shape = c.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[hx, hy, h])
            visual = c.createVisualShape(pybullet.GEOM_BOX, halfExtents=[hx, hy, h], rgbaColor=[0.6, 0.6, 0.65, 1])
            walls.append(c.createMultiBody(0, shape, visual, basePosition=[cx, cy, h]))
        return walls

    def _rest_point(self) -> tuple[float, float]:
        """Where the robot settles when the world is built: the origin, or the roomiest point of another arena."""
        if self.config.arena.is_plain_square:
            return 0.0, 0.0
        from trajgen.arena import ArenaGeometry

        grid, h, origin = ArenaGeometry.of(self.config)._coarse
        iy, ix = np.unravel_index(np.argmax(grid), grid.shape)
        z = origin + h * (ix + 1j * iy)
        return float(z.real), float(z.imag)

    def _static_box(self, centre: complex, length: float, width: float, yaw: float) -> int:
        """A static box of ``length`` × ``width`` (m) footprint and the wall height, turned by ``yaw``."""
        c, h = self.client, self.config.arena.wall_height_m / 2
        half = [length / 2, width / 2, h]
        shape = c.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half)
        visual = c.createVisualShape(pybullet.GEOM_BOX, halfExtents=half, rgbaColor=[0.6, 0.6, 0.65, 1])
        return c.createMultiBody(0, shape, visual, basePosition=[centre.real, centre.imag, h],
                                 baseOrientation=yaw_quaternion(yaw))

    def _build_arena(self) -> list[int]:
        """Walls along every side of the boundary, then the inner walls and obstacles, all static
        (:mod:`trajgen.arena` holds the polygons the kinematic backend and the policy use)."""
        from trajgen.arena import ArenaGeometry

        a, c = self.config.arena, self.client
        geometry = ArenaGeometry.of(self.config)
        t, h = a.wall_thickness_m, a.wall_height_m / 2
        bodies = []
        b = geometry.boundary
        # A corner of the boundary is convex when the walk turns left there; only there does the outside leave a
        # gap between two sides' boxes, and only there can a box run on past its side without entering the arena.
        turn = ((b - np.roll(b, 1)).conjugate() * (np.roll(b, -1) - b)).imag
        convex = turn > 0
        for k, (p, q) in enumerate(zip(b, np.roll(b, -1), strict=True)):
            along = (q - p) / abs(q - p)
            before, after = t * convex[k], t * convex[(k + 1) % len(b)]  # run past the convex ends by a thickness
            start, end = p - along * before, q + along * after
            centre = (start + end) / 2 - 1j * along * t / 2  # the inner face lies on the side
            bodies.append(self._static_box(centre, abs(end - start), t, math.atan2(along.imag, along.real)))
        for wall in a.walls:
            p, q = complex(*wall.start), complex(*wall.end)
            bodies.append(self._static_box((p + q) / 2, abs(q - p), wall.thickness_m, math.atan2((q - p).imag, (q - p).real)))
        for ob in a.obstacles:
            centre = complex(*ob.centre)
            if ob.kind == "box":
                bodies.append(self._static_box(centre, ob.size_m[0], ob.size_m[1], ob.yaw_rad))
                continue
            shape = c.createCollisionShape(pybullet.GEOM_CYLINDER, radius=ob.radius_m, height=2 * h)
            visual = c.createVisualShape(pybullet.GEOM_CYLINDER, radius=ob.radius_m, length=2 * h,
                                         rgbaColor=[0.55, 0.45, 0.4, 1])
            bodies.append(c.createMultiBody(0, shape, visual, basePosition=[centre.real, centre.imag, h]))
        return bodies

    def _drive(self, v: float, omega: float) -> None:
        """Set the wheel velocity targets for forward speed ``v`` (m/s) and yaw rate ``omega`` (rad/s)."""
        r = self.config.robot
        half_sep = r.track_m * r.wheel_separation_multiplier / 2
        left = (v - omega * half_sep) / r.wheel_radius_m
        right = (v + omega * half_sep) / r.wheel_radius_m
        self._motors(targetVelocities=[left, left, right, right], forces=[r.max_wheel_torque_nm] * 4)

    def reset(self, x: float, y: float, heading: float) -> None:
        """Restore the settled robot and place it at (``x``, ``y``) metres facing ``heading`` radians."""
        c = self.client
        c.restoreState(self._settled)
        c.resetBasePositionAndOrientation(self.robot, [x, y, self._rest_z], yaw_quaternion(heading))
        c.resetBaseVelocity(self.robot, [0, 0, 0], [0, 0, 0])
        for j in self.wheels:
            c.resetJointState(self.robot, j, 0.0, 0.0)
        self._yaw_integral = 0.0
        self._drive(0.0, 0.0)

    def step(self, v_cmd: float, omega_cmd: float) -> None:
        """Hold the command (m/s, rad/s) for one control period (``config.substeps`` physics steps).

        A PI loop on the measured yaw rate, run at the physics rate, adjusts the wheel-speed difference so that
        the achieved yaw rate follows the command despite skid-steer slip (an open-loop Husky turns at only
        0.2–0.6 of the commanded rate in pybullet; docs/trajgen.md, "Calibration").
        """
        r, ts = self.config.robot, self.config.physics.timestep_s
        for _ in range(self.config.substeps):
            if r.yaw_kp or r.yaw_ki:
                error = omega_cmd - self._base_velocity()[1][2]
                self._yaw_integral += error * ts
                self._drive(v_cmd, omega_cmd + r.yaw_kp * error + r.yaw_ki * self._yaw_integral)
            else:
                self._drive(v_cmd, omega_cmd)
            self._step_sim()

    def pose(self) -> tuple[float, float, float]:
        """Ground-truth planar pose: x (m), y (m), yaw (rad, counter-clockwise from +x)."""
        pos, orn = self.client.getBasePositionAndOrientation(self.robot)
        _, _, yaw = self.client.getEulerFromQuaternion(orn)
        return pos[0], pos[1], yaw

    def wall_contacts(self) -> int:
        """Number of contact points between the robot and the walls right now."""
        return sum(len(self.client.getContactPoints(self.robot, w)) for w in self.walls)

    def render_top_down(self, width: int = 320, height: int = 320) -> np.ndarray:
        """An RGB image (height, width, 3) uint8 of the arena seen from above, by pybullet's software renderer."""
        (x0, x1), (y0, y1) = self.config.arena.extent
        half = max(x1 - x0, y1 - y0) / 2 + self.config.arena.wall_thickness_m
        mx, my = (x0 + x1) / 2, (y0 + y1) / 2
        c = self.client
        view = c.computeViewMatrix([mx, my, 12.0], [mx, my, 0], [0, 1, 0])
        fov = math.degrees(2 * math.atan(half / 12.0)) * 1.05
        proj = c.computeProjectionMatrixFOV(fov, width / height, 0.1, 30.0)
        _, _, rgba, _, _ = c.getCameraImage(
            width, height, view, proj, renderer=pybullet.ER_TINY_RENDERER
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[..., :3].copy()

    def close(self) -> None:
        if self.client is not None:
            with contextlib.suppress(Exception):
                self.client.disconnect()
            self.client = None

    def __del__(self) -> None:  # BulletClient disconnects in its own __del__ too; being explicit avoids leaks
        self.close()
