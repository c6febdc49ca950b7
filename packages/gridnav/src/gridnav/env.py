"""The environment, reached only by its Gymnasium id, and the velocities gridnav reads from its observations."""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np

from gridnav.errors import EnvError

__all__ = ["DEFAULT_ENV", "make_env", "ego_velocity", "observed_velocity"]

#: trajgen's square arena. The ``module:id`` form makes gymnasium import ``trajgen`` by name, which registers the
#: id; gridnav's own code never imports it (tests/test_architecture.py).
DEFAULT_ENV = "trajgen:trajgen/HuskySquare-v0"


def make_env(env_id: str = DEFAULT_ENV, **kwargs: Any) -> gymnasium.Env:
    """``gymnasium.make(env_id, **kwargs)``, with an unknown id as one :class:`EnvError` line.

    ``env_id`` is a registered id, or ``module:id`` to have gymnasium import the module that registers it.
    """
    try:
        return gymnasium.make(env_id, **kwargs)
    except (gymnasium.error.Error, ModuleNotFoundError) as exc:
        known = sorted(i for i in gymnasium.registry if i.startswith("trajgen/"))
        hint = f"registered trajgen ids: {', '.join(known)}" if known else \
            f"use an id such as {DEFAULT_ENV!r} (module:id imports the module that registers it)"
        raise EnvError(f"expected a registered Gymnasium environment id, got {env_id!r} "
                       f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}); {hint}") from None


def observed_velocity(obs: dict, *, odometry: bool = False) -> tuple[float, float]:
    """``(v m/s, ω rad/s)`` of the last step from an observation: the true ones, or the noisy odometry's.

    Raises
    ------
    EnvError
        When the observation lacks the keys (the ``odom_`` ones need the environment's ``noise.enabled``).
    """
    prefix = "odom_" if odometry else ""
    try:
        return float(np.asarray(obs[prefix + "lin_vel"]).reshape(-1)[0]), \
            float(np.asarray(obs[prefix + "yaw_rate"]).reshape(-1)[0])
    except KeyError:
        raise EnvError(f"expected observations with {prefix}lin_vel and {prefix}yaw_rate, got keys "
                       f"{sorted(obs)}; for odometry make the environment with noise enabled") from None


def ego_velocity(lin_vel: float, yaw_rate: float, dt_s: float) -> np.ndarray:
    """The network's egocentric input (3,) float32, ``[v, sin(ω·dt), cos(ω·dt)]``, as trajgen records it."""
    turn = float(yaw_rate) * float(dt_s)
    return np.array([lin_vel, np.sin(turn), np.cos(turn)], dtype=np.float64).astype(np.float32)
