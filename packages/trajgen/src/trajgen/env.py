"""``trajgen/HuskySquare-v0`` and the other arenas' ids: a Clearpath Husky in a walled arena, as a Gymnasium environment."""

from __future__ import annotations

import dataclasses
import os
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from trajgen.arena import ArenaGeometry
from trajgen.backends import Backend, make_backend
from trajgen.config import N_ACTIONS, EnvConfig, action_to_cmd_ang, from_dict, replace_path
from trajgen.odometry import STRAIGHT, LatencyQueue, Odometry, heading32, step_velocities
from trajgen.recorder import draw_start

Observation = dict[str, np.ndarray]  # key -> float32 array, as in the observation space


def _position_box(config: EnvConfig) -> spaces.Box:
    """The observation box of the position: the arena's bounding box (as before for the square)."""
    if config.arena.is_plain_square:
        half = np.float32(config.arena.half_m)
        return spaces.Box(-half, half, shape=(2,), dtype=np.float32)
    (x0, x1), (y0, y1) = config.arena.extent
    return spaces.Box(np.array([x0, y0], dtype=np.float32), np.array([x1, y1], dtype=np.float32), dtype=np.float32)


class HuskySquareEnv(gym.Env[dict[str, Any], np.int64]):
    """A Husky driving at constant forward speed, steered by 7 discrete yaw-rate commands.

    ## Description
    A pybullet simulation (``backend="physics"``, default) or a kinematic unicycle (``backend="kinematic"``) of
    the Clearpath Husky UGV inside a walled arena: by default a square of side ``arena.side_m`` (6.4 m) centred
    on the origin; ``arena`` (an :class:`~trajgen.config.ArenaConfig` or a dict of its fields) gives any other
    (a rectangle, a circle, a polygon, inner walls, box and cylinder obstacles), and the ids
    ``trajgen/HuskyCircle-v0``, ``trajgen/HuskyRectangle-v0`` and ``trajgen/HuskyObstacles-v0`` name three.
    The robot always drives forward at ``robot.forward_speed_mps``; each action sets its yaw-rate command for
    one control period ``dt_s``.

    ## Action space
    ``Discrete(7)``: action k commands an angular velocity of −2.25 + 0.75·k rad/s (k = 3 drives straight).

    ## Observation space
    A ``Dict`` of ground-truth odometry after the step (the ``ground_truth/state`` topic of a ROS setup):

    | key | shape | unit | meaning |
    |---|---|---|---|
    | ``position`` | (2,) | m | x, y of the base in the world frame |
    | ``heading`` | (1,) | rad | yaw counter-clockwise from +x, in [−π, π) |
    | ``lin_vel`` | (1,) | m/s | mean egocentric forward speed over the last step |
    | ``yaw_rate`` | (1,) | rad/s | mean yaw rate over the last step |

    With ``noise.enabled`` the same four keys with an ``odom_`` prefix carry the noisy odometry.
    After ``reset`` the velocities are zero.

    ## Rewards and episode end
    The reward is always 0 (this environment generates data; it is not a task). Episodes never terminate;
    they are truncated after ``n_steps`` steps (100 by default; ``gym.make(ID, n_steps=50)`` changes it).

    ## Starting state
    Uniform position in the central ``2·start_half_width_m`` square (2.1 × 2.1 m), or anywhere in the arena with
    ``start_region="free"``, at least the robot's half-length from every wall and obstacle; uniform heading.

    ## Arguments
    ``config`` (an :class:`~trajgen.config.EnvConfig` or a nested dict; unknown keys are errors),
    ``render_mode`` (``"human"`` opens pybullet's GUI, ``"rgb_array"`` renders a top-down image of the arena
    and the robot), and keyword overrides of the top-level ``EnvConfig`` fields (e.g. ``backend="kinematic"``,
    ``dt_s=0.1``, ``arena={"shape": "circle", "side_m": 7.22}``).

    ## Version history
    - v0: initial version. Arenas other than the square came later under their own ids; the square's episodes
      are unchanged (tested against values recorded before).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 5}

    def __init__(
        self, config: EnvConfig | dict[str, Any] | None = None, render_mode: str | None = None, **overrides: Any
    ):
        if isinstance(config, dict) or config is None:
            config = from_dict(EnvConfig, config)
        for key, value in overrides.items():
            config = replace_path(config, key, value)
        config = from_dict(EnvConfig, dataclasses.asdict(config))  # re-validate the combination
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: expected one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.config = config
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": max(1, round(1 / config.dt_s))}
        self.action_space = spaces.Discrete(N_ACTIONS)
        pi = np.float32(np.pi)
        # A mean yaw rate is a wrapped heading change over dt, so it is bounded by π/dt; forward speed by 10 m/s,
        # ten times the Husky's top speed, which leaves room for collision transients.
        odometry: dict[str, spaces.Space[Any]] = {
            "position": _position_box(config),
            "heading": spaces.Box(-pi, pi, shape=(1,), dtype=np.float32),
            "lin_vel": spaces.Box(-10.0, 10.0, shape=(1,), dtype=np.float32),
            "yaw_rate": spaces.Box(-pi / config.dt_s, pi / config.dt_s, shape=(1,), dtype=np.float32),
        }
        if config.noise.enabled:
            # Dead-reckoned odometry drifts without bound in principle; 100 arena sides is a safe box.
            (x0, x1), (y0, y1) = config.arena.extent
            drift = np.float32(100 * max(abs(x0), abs(x1), abs(y0), abs(y1)) * 2)
            noisy = {
                "odom_position": spaces.Box(-drift, drift, shape=(2,), dtype=np.float32),
                "odom_heading": spaces.Box(-pi, pi, shape=(1,), dtype=np.float32),
                "odom_lin_vel": spaces.Box(-10.0, 10.0, shape=(1,), dtype=np.float32),
                "odom_yaw_rate": spaces.Box(-np.float32(1e3), np.float32(1e3), shape=(1,), dtype=np.float32),
            }
            odometry.update(noisy)
        self.observation_space = spaces.Dict(odometry)
        self._backend: Backend | None = None
        self._pos = np.zeros((2, 2))  # previous and current position
        self._hd = np.zeros(2)
        self._odom: Odometry | None = None
        self._latency = LatencyQueue(config.noise.latency_steps, STRAIGHT)
        self._t = 0

    def _ensure_backend(self) -> Backend:
        if self._backend is None:
            gui = self.render_mode == "human" and self.config.backend == "physics"
            if gui and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
                # pybullet's GUI ends the whole process when there is no X server; degrade instead.
                gym.logger.warn("render_mode='human' needs a display (DISPLAY is unset); running headless instead")
                gui = False
            self._backend = make_backend(self.config, 1, gui=gui)
        return self._backend

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Observation, dict[str, Any]]:
        """Start a new episode; ``options`` may give ``position`` (2,) m and ``heading`` rad explicitly."""
        super().reset(seed=seed)
        options = options or {}
        pos, hd = draw_start(self.np_random, 1, self.config)
        if "position" in options:
            pos = np.asarray(options["position"], dtype=np.float64).reshape(1, 2)
            if self.config.arena.is_plain_square:
                limit = self.config.arena.half_m - self.config.robot.half_length_m
                if not np.all(np.abs(pos) < limit):
                    raise ValueError(f"options['position']: expected |x|, |y| < {limit:.3f} m (inside the arena), got {pos[0]}")
            else:
                room = float(ArenaGeometry.of(self.config).clearance(np.array([pos[0, 0] + 1j * pos[0, 1]]))[0])
                if not room >= self.config.robot.half_length_m:  # as the start positions are drawn
                    raise ValueError(
                        f"options['position']: expected a point at least {self.config.robot.half_length_m:.3f} m from "
                        f"every wall and obstacle (where the robot fits), got {pos[0]}, {room:.3f} m from the nearest"
                    )
        if "heading" in options:
            hd = np.asarray(options["heading"], dtype=np.float64).reshape(1)
        backend = self._ensure_backend()
        backend.reset(pos, hd)
        p, h = backend.poses()
        self._pos = np.repeat(p, 2, axis=0)
        self._hd = np.repeat(h, 2)
        noise = self.config.noise
        self._odom = Odometry(p[0], float(h[0]), noise, self.config.dt_s) if noise.enabled else None
        self._latency = LatencyQueue(noise.latency_steps, STRAIGHT)
        self._t = 0
        return self._observation(0.0, 0.0, advance_odometry=False), {"cmd_ang": 0.0}

    def step(self, action: int | np.integer) -> tuple[Observation, float, bool, bool, dict[str, Any]]:
        if self._backend is None:
            raise RuntimeError("call reset() before step(): the episode has no start pose yet")
        if not self.action_space.contains(action):
            raise ValueError(f"action: expected an integer in [0, {N_ACTIONS - 1}], got {action!r}")
        backend = self._ensure_backend()
        applied = self._latency.push(int(action))
        backend.step(self.config.robot.forward_speed_mps, np.array([action_to_cmd_ang(applied)]))
        p, h = backend.poses()
        self._pos = np.stack([self._pos[1], p[0]])
        self._hd = np.array([self._hd[1], h[0]])
        lin_vel, ang_vel = step_velocities(self._pos, self._hd, self.config.dt_s)
        info: dict[str, Any] = {"cmd_ang": float(action_to_cmd_ang(int(action))), "applied_cmd_ang": float(action_to_cmd_ang(applied))}
        contacts = backend.wall_contacts()
        if contacts is not None:  # the physics backend; the kinematic one has no wall bodies
            info["wall_contacts"] = contacts
        if self.render_mode == "human":
            self.render()
        self._t += 1
        truncated = self._t >= self.config.n_steps
        return self._observation(float(lin_vel[0]), float(ang_vel[0])), 0.0, False, truncated, info

    def _observation(self, lin_vel: float, yaw_rate: float, *, advance_odometry: bool = True) -> Observation:
        obs = {
            "position": self._pos[1].astype(np.float32),
            "heading": np.array([heading32(self._hd[1])], dtype=np.float32),
            "lin_vel": np.array([lin_vel], dtype=np.float32),
            "yaw_rate": np.array([yaw_rate], dtype=np.float32),
        }
        if self._odom is not None:
            v = w = 0.0
            if advance_odometry:
                z = self.np_random.standard_normal(2)
                v, w = self._odom.step(lin_vel, yaw_rate, z[0], z[1])
            obs.update(
                odom_position=self._odom.pos.astype(np.float32),
                odom_heading=np.array([heading32(self._odom.hd)], dtype=np.float32),
                odom_lin_vel=np.array([v], dtype=np.float32),
                odom_yaw_rate=np.array([w], dtype=np.float32),
            )
        return obs

    def render(self) -> np.ndarray | None:
        if self.render_mode == "rgb_array":
            return self._ensure_backend().render_top_down()
        return None

    def close(self) -> None:
        if self._backend is not None:
            self._backend.close()
            self._backend = None



#: The environment is not square-specific; this is its general name.
HuskyArenaEnv = HuskySquareEnv
