"""The odometry model: velocities measured from poses, their noise, dead reckoning, and actuation latency.

One model for the Gymnasium environment (:mod:`trajgen.env`, one step at a time) and the dataset recorder
(:mod:`trajgen.recorder`, whole trajectories at once):

- :func:`step_velocities`: the mean forward speed and yaw rate of a step, from consecutive ground-truth poses;
- :func:`noisy_velocities`: the velocity motion model's noise on them, ``rel·|true value| + floor``;
- dead reckoning of the noisy velocities from the true start pose with the mid-step heading, online
  (:class:`Odometry`, the env) or for a whole trajectory (:func:`dead_reckon`, the recorder);
- :class:`LatencyQueue`: the FIFO that delays each steering command by ``latency_steps`` control periods.

The online and the whole-trajectory dead reckoning are the same recurrence summed in a different order (running
sums vs. ``numpy.cumsum`` from the start pose), so their poses agree to rounding (about 1e-15 relative), not bit
for bit; each is kept as it is because the bytes of the env's observations and of the datasets depend on it.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator
from typing import Generic, TypeVar

import numpy as np

from trajgen.config import EnvConfig, NoiseConfig

#: The action with zero angular velocity, applied while a latency queue fills.
STRAIGHT = 3

A = TypeVar("A")
F = TypeVar("F", float, np.ndarray)  # a scalar velocity (the env) or an array of them (the recorder)


def wrap_angle(a: np.ndarray | float) -> np.ndarray:
    """Wrap angle(s) ``a`` (rad) to [−π, π)."""
    a = np.asarray(a, dtype=np.float64)
    out = a - (2 * np.pi) * np.round(a / (2 * np.pi))  # 3x faster than np.remainder; lands in [−π, π]
    return np.where(out >= np.pi, out - 2 * np.pi, out)


def heading32(a: np.ndarray | float) -> np.ndarray:
    """Wrap to [−π, π) and cast to float32 without rounding up to +π."""
    out = np.asarray(wrap_angle(a), dtype=np.float32)
    return np.where(out >= np.float32(np.pi), -np.float32(np.pi), out)


def step_velocities(pos: np.ndarray, hd: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Mean forward speed and yaw rate of each step from consecutive poses.

    Parameters
    ----------
    pos : (..., T+1, 2) float, metres
    hd : (..., T+1) float, radians
    dt : float, seconds

    Returns
    -------
    lin_vel : (..., T) float, m/s, signed by the displacement's projection on the step's mean heading
    ang_vel : (..., T) float, rad/s, the wrapped heading change over dt
    """
    dpos = np.diff(pos, axis=-2)
    dhd = wrap_angle(np.diff(hd, axis=-1))
    mid = hd[..., :-1] + dhd / 2
    along = dpos[..., 0] * np.cos(mid) + dpos[..., 1] * np.sin(mid)
    sign = np.where(along < 0, -1.0, 1.0)
    return sign * np.hypot(dpos[..., 0], dpos[..., 1]) / dt, dhd / dt


def ego_velocity(
    lin_vel: np.ndarray, ang_vel: np.ndarray, dt: float, dtype: type[np.floating] = np.float32
) -> np.ndarray:
    """The network input (..., T, 3) of ``dtype``: [lin_vel, sin(ang_vel·dt), cos(ang_vel·dt)]."""
    out = np.empty((*np.shape(lin_vel), 3), dtype=dtype)
    turn = ang_vel * dt
    out[..., 0] = lin_vel
    out[..., 1] = np.sin(turn)
    out[..., 2] = np.cos(turn)
    return out


def pose_fields(pos: np.ndarray, hd: np.ndarray, dt: float) -> dict[str, np.ndarray]:
    """The fields of datasets/FORMAT.md that poses alone give: ``init_pos``, ``init_hd``, ``target_pos``,
    ``target_hd``, ``lin_vel``, ``ang_vel`` and ``ego_vel`` (float32), from poses ``pos`` (n, T+1, 2) m and ``hd``
    (n, T+1) rad at steps of ``dt`` s: the simulated trajectories' and the imported windows'."""
    lin_vel, ang_vel = step_velocities(pos, hd, dt)
    return {
        "init_pos": pos[:, 0].astype(np.float32),
        "init_hd": heading32(hd[:, 0]),
        "target_pos": pos[:, 1:].astype(np.float32),
        "target_hd": heading32(hd[:, 1:]),
        "lin_vel": lin_vel.astype(np.float32),
        "ang_vel": ang_vel.astype(np.float32),
        "ego_vel": ego_velocity(lin_vel, ang_vel, dt),
    }


def noisy_velocities(lin_vel: F, ang_vel: F, z_lin: F, z_ang: F, noise: NoiseConfig) -> tuple[F, F]:
    """The reported forward speed and yaw rate: the true ones plus ``z · (rel·|true value| + floor)``.

    ``z_lin`` and ``z_ang`` are standard normals of the shape of ``lin_vel`` and ``ang_vel`` (scalars or arrays);
    the result has that shape too.
    """
    v = lin_vel + z_lin * (noise.lin_vel_rel_std * np.abs(lin_vel) + noise.lin_vel_std_mps)
    w = ang_vel + z_ang * (noise.ang_vel_rel_std * np.abs(ang_vel) + noise.ang_vel_std_radps)
    return v, w


class Odometry:
    """Online dead reckoning of one robot from its true start pose (the env's odometry).

    Each :meth:`step` adds the noise of :func:`noisy_velocities` to the step's true velocities and moves the
    estimate by ``v·dt`` along the mid-step heading ``hd + w·dt/2``.

    Parameters
    ----------
    pos : (2,) float, metres
        True start position.
    hd : float, radians
        True start heading.
    noise : NoiseConfig
    dt_s : float
        Control period (s).
    """

    def __init__(self, pos: np.ndarray, hd: float, noise: NoiseConfig, dt_s: float):
        self.pos = np.array(pos, dtype=np.float64)
        self.hd = hd
        self.noise = noise
        self.dt_s = dt_s

    def step(self, lin_vel: float, ang_vel: float, z_lin: float, z_ang: float) -> tuple[float, float]:
        """Advance by one step of true velocities (m/s, rad/s) with noise draws ``z``; return the noisy (v, ω)."""
        dt = self.dt_s
        v, w = noisy_velocities(lin_vel, ang_vel, z_lin, z_ang, self.noise)
        mid = self.hd + w * dt / 2
        self.pos = self.pos + v * dt * np.array([np.cos(mid), np.sin(mid)])
        self.hd = self.hd + w * dt
        return v, w


def dead_reckon(
    init_pos: np.ndarray, init_hd: np.ndarray, v: np.ndarray, w: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Whole-trajectory dead reckoning (the recorder's odometry): poses (n, T, 2) and (n, T) after each step.

    ``init_pos`` (n, 2) and ``init_hd`` (n,) are the true start; ``v`` and ``w`` (n, T) the noisy velocities.
    """
    hd = init_hd[:, None] + np.cumsum(w * dt, axis=1)
    mid = hd - w * dt / 2
    pos = init_pos[:, None, :] + np.cumsum(np.stack([np.cos(mid), np.sin(mid)], axis=-1) * (v * dt)[..., None], axis=1)
    return pos, hd


def odometry_fields(
    init_pos: np.ndarray,
    init_hd: np.ndarray,
    lin_vel: np.ndarray,
    ang_vel: np.ndarray,
    z: np.ndarray,
    config: EnvConfig,
) -> dict[str, np.ndarray]:
    """The ``odom_*`` dataset fields: velocity-model noise on (v, ω), dead-reckoned from the true start pose.

    ``z`` (n, T, 2) are standard normals, for the forward speed and the yaw rate.
    """
    dt = config.dt_s
    v, w = noisy_velocities(lin_vel, ang_vel, z[..., 0], z[..., 1], config.noise)
    pos, hd = dead_reckon(init_pos, init_hd, v, w, dt)
    return {
        "odom_pos": pos.astype(np.float32),
        "odom_hd": heading32(hd),
        "odom_lin_vel": v.astype(np.float32),
        "odom_ang_vel": w.astype(np.float32),
        "odom_ego_vel": ego_velocity(v, w, dt),
    }


class LatencyQueue(Generic[A]):
    """Actuation latency: a FIFO of ``steps`` commands, filled with ``fill`` (straight driving) at the start.

    :meth:`push` queues the command chosen now and returns the one applied now, chosen ``steps`` periods ago
    (the command itself when ``steps`` is 0). Iterating gives the commands still queued, oldest first: what
    the policy's wall override predicts through.
    """

    def __init__(self, steps: int, fill: A):
        self._queue: deque[A] = deque([fill] * steps)

    def push(self, action: A) -> A:
        self._queue.append(action)
        return self._queue.popleft()

    def __iter__(self) -> Iterator[A]:
        return iter(self._queue)

    def __len__(self) -> int:
        return len(self._queue)
