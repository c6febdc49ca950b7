"""Driving the robot: the outbound explorer and the homing controller, both over the environment's 7 actions.

``trajgen/HuskySquare-v0`` and its siblings drive forward at a constant speed; action k commands the yaw rate
``−2.25 + 0.75·k`` rad/s for one control period (the environment's docstring). :data:`COMMANDS` is that table;
:func:`check_commands` compares it with what the environment reports in ``info["cmd_ang"]``, so that another
environment fails with one line instead of steering wrongly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gridnav.arena import Arena
from gridnav.errors import EnvError, GridnavError

__all__ = ["COMMANDS", "Exploration", "Explorer", "Homing", "steer", "check_commands", "wrap"]

#: Yaw-rate command of each action (rad/s): ``trajgen/HuskySquare-v0``'s ``Discrete(7)``.
COMMANDS = -2.25 + 0.75 * np.arange(7)


def wrap(angle):
    """Angles (rad) wrapped to [−π, π)."""
    return (np.asarray(angle, dtype=np.float64) + np.pi) % (2 * np.pi) - np.pi


def check_commands(action: int, info: dict) -> None:
    """Raise :class:`EnvError` unless ``info["cmd_ang"]`` after ``action`` is :data:`COMMANDS`\\ [action]."""
    got = info.get("cmd_ang")
    if got is None or not np.isclose(float(got), COMMANDS[action], atol=1e-9):
        raise EnvError(f"expected an environment whose action {action} commands {COMMANDS[action]:g} rad/s (the "
                       f"trajgen Husky ids), got info['cmd_ang']={got!r}; use a trajgen/Husky*-v0 id")


@dataclass(frozen=True)
class Exploration:
    """The outbound explorer: a random walk over the commands that keeps away from the walls.

    Attributes
    ----------
    margin_m : float
        Least clearance (m) from every wall face of the poses ``lookahead_steps`` ahead that a command may lead to.
    lookahead_steps : int
        How far ahead (control periods) a command is held to test it.
    turn_probability : float
        Chance per step of drawing a new command when the current one is safe.
    weights : tuple of float
        Relative chance of each of the 7 commands when one is drawn (straight ahead the likeliest).
    home_clearance_m : float
        Least clearance (m) of the home position, drawn uniformly over the free area.
    """

    margin_m: float = 0.8
    lookahead_steps: int = 6
    turn_probability: float = 0.2
    weights: tuple[float, ...] = (1.0, 2.0, 3.0, 4.0, 3.0, 2.0, 1.0)
    home_clearance_m: float = 0.8

    def __post_init__(self) -> None:
        if len(self.weights) != len(COMMANDS) or min(self.weights) < 0 or sum(self.weights) <= 0:
            raise GridnavError(f"expected 7 non-negative command weights, got {self.weights}")
        if not (0 <= self.turn_probability <= 1 and self.margin_m >= 0 and self.lookahead_steps >= 1):
            raise GridnavError(f"expected margin_m >= 0, lookahead_steps >= 1 and turn_probability in [0, 1], got "
                               f"{self.margin_m}, {self.lookahead_steps}, {self.turn_probability}")


class Explorer:
    """Chooses outbound actions from the true pose (the experimenter drives; no estimator sees this).

    Parameters
    ----------
    arena : Arena
    speed_mps : float
        The robot's constant forward speed (m/s).
    dt_s : float
        Control period (s).
    params : Exploration
    rng : numpy.random.Generator
        The explorer's own generator (one per trial).
    """

    def __init__(self, arena: Arena, speed_mps: float, dt_s: float, params: Exploration, rng: np.random.Generator):
        self.arena, self.params, self.rng = arena, params, rng
        # Arc end points of each command held for 1..lookahead steps, in the robot's frame: (7, L, 2) m.
        t = dt_s * np.arange(1, params.lookahead_steps + 1)
        w = COMMANDS[:, None]
        turn = w * t
        safe_w = np.where(w == 0, 1.0, w)
        fwd = np.where(w == 0, speed_mps * t, speed_mps * np.sin(turn) / safe_w)
        side = np.where(w == 0, 0.0, speed_mps * (1 - np.cos(turn)) / safe_w)
        self._arc = np.stack([fwd, side], axis=-1)
        self._p = np.asarray(params.weights) / np.sum(params.weights)
        self.action = 3

    def act(self, position, heading: float) -> int:
        """The next action (0-6) from the true position (2,) m and heading (rad)."""
        c, s = np.cos(heading), np.sin(heading)
        rot = np.array([[c, -s], [s, c]])
        ahead = np.asarray(position, dtype=np.float64) + self._arc @ rot.T  # (7, L, 2)
        room = self.arena.clearance(ahead).min(-1)  # (7,)
        safe = room >= self.params.margin_m
        if not safe.any():
            self.action = int(np.argmax(room))
        elif not safe[self.action] or self.rng.random() < self.params.turn_probability:
            p = np.where(safe, self._p, 0.0)
            self.action = int(self.rng.choice(len(COMMANDS), p=p / p.sum()))
        return self.action


@dataclass(frozen=True)
class Homing:
    """The homing controller and when it stops.

    Attributes
    ----------
    arrive_radius_m : float
        The estimate says "arrived" when its goal vector is shorter than this (m). Above the robot's least turning
        radius (0.5 m/s / 2.25 rad/s = 0.22 m), so that a goal beside the robot is still reached.
    max_steps : int
        Homing gives up after this many control periods (300 = 30 m at 0.1 m per step, three diagonals of the
        6.4 m square).
    """

    arrive_radius_m: float = 0.3
    max_steps: int = 300

    def __post_init__(self) -> None:
        if not (self.arrive_radius_m > 0 and self.max_steps >= 1):
            raise GridnavError(f"expected arrive_radius_m > 0 and max_steps >= 1, got {self.arrive_radius_m} and "
                               f"{self.max_steps}")


def steer(goal_vector, heading: float, dt_s: float) -> int:
    """The action whose yaw rate best turns ``heading`` (rad) toward ``goal_vector`` (2,) m within one step.

    The wanted turn is the bearing of the goal vector minus the heading, wrapped; the command closest to
    ``turn / dt`` is taken (saturating at ±2.25 rad/s).
    """
    v = np.asarray(goal_vector, dtype=np.float64)
    turn = float(wrap(np.arctan2(v[1], v[0]) - heading))
    return int(np.argmin(np.abs(COMMANDS - turn / dt_s)))
