"""Drive a backend with the policy and record trajectories in the dataset's field layout.

The same code records the physics and the kinematic backends, so both give the same fields, dtypes and
conventions (datasets/FORMAT.md). All randomness of a batch of episodes is drawn up front by
:func:`draw_episodes` from one generator, so the two backends consume identical draws for the same seed.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from trajgen.arena import ArenaGeometry, start_box
from trajgen.backends import Backend
from trajgen.config import EnvConfig, action_to_cmd_ang
from trajgen.kinematic import KinematicHusky
from trajgen.odometry import STRAIGHT, LatencyQueue, odometry_fields, pose_fields, step_velocities
from trajgen.policy import WallAvoidingRandomPolicy

#: What :func:`record_stepwise` asks for the actions (n,) of a step: ``policy(pos (n, 2), hd (n,), proposals
#: (n,), queued)``, ``queued`` being the actions that latency will still apply first (as
#: :meth:`WallAvoidingRandomPolicy.__call__ <trajgen.policy.WallAvoidingRandomPolicy.__call__>`).
Policy = Callable[[np.ndarray, np.ndarray, np.ndarray, Iterable[np.ndarray]], np.ndarray]


@dataclass(frozen=True)
class EpisodeDraws:
    """The random inputs of ``n`` episodes.

    Attributes
    ----------
    start_pos : (n, 2) float64, metres
    start_hd : (n,) float64, radians in [−π, π)
    proposals : (n, T) int8, the policy's uniform action proposals
    noise : (n, T, 2) float64 standard normals for odometry noise (forward speed, yaw rate), or None
    """

    start_pos: np.ndarray
    start_hd: np.ndarray
    proposals: np.ndarray
    noise: np.ndarray | None

    def __getitem__(self, sl: slice) -> EpisodeDraws:
        return EpisodeDraws(
            self.start_pos[sl], self.start_hd[sl], self.proposals[sl], None if self.noise is None else self.noise[sl]
        )


def draw_start(rng: np.random.Generator, n: int, config: EnvConfig) -> tuple[np.ndarray, np.ndarray]:
    """Uniform start positions (n, 2) m over the start region and uniform headings (n,) in [−π, π).

    The region is the central ``2·start_half_width_m`` square (``start_region="centre"``) or the whole arena
    (``"free"``), less every point nearer a wall than the robot's half-length, where it would not fit at every
    heading. In the plain square the central square is free already, and one uniform draw fills it.
    """
    if config.arena.is_plain_square and config.start_region == "centre":
        w = config.start_half_width_m
        return rng.uniform(-w, w, size=(n, 2)), rng.uniform(-np.pi, np.pi, size=n)
    geometry = ArenaGeometry.of(config)
    pos = geometry.sample_free(rng, n, box=start_box(config), min_clearance=config.robot.half_length_m)
    return pos, rng.uniform(-np.pi, np.pi, size=n)


def draw_episodes(rng: np.random.Generator, n: int, config: EnvConfig) -> EpisodeDraws:
    """Draw the start poses, action proposals and (if enabled) noise of ``n`` episodes from ``rng``."""
    pos, hd = draw_start(rng, n, config)
    proposals = WallAvoidingRandomPolicy.propose(rng, n, config.n_steps)
    noise = rng.standard_normal((n, config.n_steps, 2)) if config.noise.enabled else None
    return EpisodeDraws(pos, hd, proposals, noise)


def make_policy(config: EnvConfig) -> WallAvoidingRandomPolicy:
    return WallAvoidingRandomPolicy(
        config.policy,
        config.arena,
        speed_mps=config.robot.forward_speed_mps,
        dt_s=config.dt_s,
    )


def record(backend: Backend, draws: EpisodeDraws, config: EnvConfig) -> dict[str, np.ndarray]:
    """Run ``len(draws.start_pos)`` episodes in lockstep on ``backend`` and return their fields.

    A :class:`~trajgen.kinematic.KinematicHusky` takes a fused path (same model, complex arithmetic, about
    twice as fast; the two agree to 1e-9 m, tested).
    """
    if isinstance(backend, KinematicHusky):
        return record_kinematic(draws, config)
    return record_stepwise(backend, draws, config)


def _latency_queue(n: int, steps: int) -> LatencyQueue[np.ndarray]:
    return LatencyQueue(steps, np.full(n, STRAIGHT, dtype=np.int8))


def record_kinematic(draws: EpisodeDraws, config: EnvConfig) -> dict[str, np.ndarray]:
    """The kinematic unicycle of :class:`~trajgen.kinematic.KinematicHusky`, fused with the policy.

    Positions are complex numbers z = x + iy and headings unit complex numbers u = e^{ih}; holding action a for
    one step multiplies u by e^{iω_a·dt} and moves z by the arc chord along the mid-step heading, so no
    trigonometry is evaluated per robot and step.
    """
    n, T = draws.proposals.shape
    policy = make_policy(config)
    dt, v = config.dt_s, config.robot.forward_speed_mps
    turn = action_to_cmd_ang(np.arange(7)) * dt
    rotate = np.exp(1j * turn)
    advance = v * dt * np.sinc(turn / (2 * np.pi)) * np.exp(0.5j * turn)
    limit = config.arena.half_m - config.robot.half_width_m
    geometry = None if config.arena.is_plain_square else ArenaGeometry.of(config)
    clearance = config.robot.half_width_m
    z = np.empty((n, T + 1), dtype=np.complex128)
    hd = np.empty((n, T + 1))
    actions = np.empty((n, T), dtype=np.int8)
    applied = np.empty((n, T), dtype=np.int8)
    z[:, 0] = draws.start_pos[:, 0] + 1j * draws.start_pos[:, 1]
    hd[:, 0] = draws.start_hd
    u = np.exp(1j * draws.start_hd)
    queue = _latency_queue(n, config.noise.latency_steps)
    for t in range(T):
        zt = z[:, t]
        a = policy.choose(zt, u, draws.proposals[:, t], queue)
        actions[:, t] = a
        b = applied[:, t] = queue.push(a)
        zn = zt + u * advance[b]
        if geometry is not None:  # any other arena: the centre slides along the face it would cross
            zn = geometry.push_out(zn, clearance, previous=zt)
        elif np.abs(zn.real).max() > limit or np.abs(zn.imag).max() > limit:  # a wall stops the centre
            zn = np.clip(zn.real, -limit, limit) + 1j * np.clip(zn.imag, -limit, limit)
        z[:, t + 1] = zn
        u = u * rotate[b]
        hd[:, t + 1] = hd[:, t] + turn[b]
    pos = np.stack([z.real, z.imag], axis=-1)
    return trajectory_fields(pos, hd, actions, config, applied=applied, noise=draws.noise)


def record_stepwise(
    backend: Backend, draws: EpisodeDraws, config: EnvConfig, *, policy: Policy | None = None
) -> dict[str, np.ndarray]:
    """The generic loop: ask the policy, step the backend, read the poses, one control period at a time.

    ``policy`` defaults to the config's :class:`~trajgen.policy.WallAvoidingRandomPolicy`.
    """
    n, T = draws.proposals.shape
    policy = make_policy(config) if policy is None else policy
    pos = np.empty((n, T + 1, 2))
    hd = np.empty((n, T + 1))
    actions = np.empty((n, T), dtype=np.int8)
    applied = np.empty((n, T), dtype=np.int8)
    backend.reset(draws.start_pos, draws.start_hd)
    pos[:, 0], hd[:, 0] = backend.poses()
    queue = _latency_queue(n, config.noise.latency_steps)
    for t in range(T):
        a = policy(pos[:, t], hd[:, t], draws.proposals[:, t], queue)
        actions[:, t] = a
        applied[:, t] = queue.push(a)
        backend.step(config.robot.forward_speed_mps, action_to_cmd_ang(applied[:, t]))
        pos[:, t + 1], hd[:, t + 1] = backend.poses()
    return trajectory_fields(pos, hd, actions, config, applied=applied, noise=draws.noise)


def trajectory_fields(
    pos: np.ndarray,
    hd: np.ndarray,
    actions: np.ndarray,
    config: EnvConfig,
    *,
    applied: np.ndarray | None = None,
    noise: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Dataset fields (datasets/FORMAT.md) from poses (n, T+1, 2) and (n, T+1) and actions (n, T).

    ``applied`` (n, T), the actions after latency, is needed with ``config.noise.latency_steps``; ``noise``
    (n, T, 2), the standard normals of the odometry noise, with ``config.noise.enabled``.
    """
    out = pose_fields(pos, hd, config.dt_s)
    out.update(action=actions.astype(np.int8), cmd_ang=action_to_cmd_ang(actions).astype(np.float32))
    if config.noise.enabled:
        if noise is None:
            raise ValueError("trajectory_fields: config.noise.enabled needs the noise draws (n, T, 2)")
        # the float64 velocities, not pose_fields' float32 ones: the odometry integrates the unrounded values
        lin_vel, ang_vel = step_velocities(pos, hd, config.dt_s)
        out.update(odometry_fields(pos[:, 0], hd[:, 0], lin_vel, ang_vel, noise, config))
    if config.noise.latency_steps:
        if applied is None:
            raise ValueError("trajectory_fields: config.noise.latency_steps needs the applied actions (n, T)")
        out["applied_cmd_ang"] = action_to_cmd_ang(applied).astype(np.float32)
    return out
