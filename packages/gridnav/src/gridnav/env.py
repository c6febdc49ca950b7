"""The environment, reached only by its Gymnasium id, and the velocities gridnav reads from its observations."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import gymnasium
import numpy as np

from gridnav.errors import EnvError

__all__ = ["DEFAULT_ENV", "EnvSettings", "env_settings", "homing_envs", "make_env", "ego_velocity",
           "observed_velocity", "probe_settings", "scaled_noise"]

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
    except (ValueError, TypeError) as exc:  # the environment refused its config (trajgen: ConfigError)
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise EnvError(f"expected a config {env_id} accepts, got {kwargs.get('config')!r}: {first}") from None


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


@dataclass(frozen=True)
class EnvSettings:
    """What gridnav reads from an environment's ``config`` (trajgen's ``EnvConfig``, a dataclass).

    Attributes
    ----------
    dt_s : float
        Control period (s).
    speed_mps : float
        Constant forward speed (m/s).
    noise : dict
        The odometry noise fields (``enabled``, the four standard deviations, ``latency_steps``).
    extent : numpy.ndarray of shape (2, 2), metres
        The arena's bounding box.
    """

    dt_s: float
    speed_mps: float
    noise: dict
    extent: np.ndarray


def env_settings(env: gymnasium.Env) -> EnvSettings:
    """:class:`EnvSettings` of an environment made by :func:`make_env`; :class:`EnvError` if it has no such config."""
    try:
        config = env.unwrapped.config  # type: ignore[attr-defined]
        return EnvSettings(float(config.dt_s), float(config.robot.forward_speed_mps),
                           dataclasses.asdict(config.noise), np.asarray(config.arena.extent, dtype=np.float64))
    except AttributeError as exc:
        raise EnvError(f"expected a trajgen Husky environment (with config.dt_s, robot, noise and arena), got "
                       f"{type(env.unwrapped).__name__} without {exc.name!r}; use a trajgen/Husky*-v0 id") from None


def scaled_noise(default: dict, scale: float) -> dict:
    """The noise config with every standard deviation (a key with ``std`` in its name) times ``scale``, enabled.

    Scale 0 keeps the ``odom_`` observations (equal to the clean ones) so that every condition reads the same keys.
    """
    if not scale >= 0:
        raise EnvError(f"expected a noise scale >= 0, got {scale}")
    return {**default, "enabled": True, **{k: float(v) * scale for k, v in default.items() if "std" in k}}


def probe_settings(env_id: str, config: dict) -> EnvSettings:
    """:class:`EnvSettings` of ``env_id`` made with ``config`` (its default noise), the environment closed again."""
    probe = make_env(env_id, config=config)
    try:
        return env_settings(probe)
    finally:
        probe.close()


def homing_envs(env_id: str, config: dict, noise_scale: float) -> tuple[EnvSettings, gymnasium.Env, gymnasium.Env]:
    """The settings of ``env_id`` under ``config``, and two environments of it for a homing condition.

    Both get ``config`` with the default noise times ``noise_scale`` (:func:`scaled_noise`) and episodes that never
    end (``n_steps`` 10⁹): the outbound runs in the first, the returns in the second (``gridnav.homing.run_trial``).
    """
    settings = probe_settings(env_id, config)
    full = {**config, "n_steps": 10**9, "noise": scaled_noise(settings.noise, noise_scale)}
    return settings, make_env(env_id, config=full), make_env(env_id, config=full)
