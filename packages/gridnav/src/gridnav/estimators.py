"""Goal vectors (issue 18, item 2): the functions of the estimators that need no training (``place``, ``oracle``,
``odometry``; ``untrained`` is ``place`` on the untrained network; ``readout`` is :mod:`gridnav.readout`).

A goal vector is the displacement from where the robot is to the goal, (2,) or (..., 2) in metres, world frame.
Each estimator is a pure function over arrays; the name in :data:`ESTIMATORS` is the one the results table uses.
"""

from __future__ import annotations

import numpy as np

from gridnav.errors import GridnavError
from gridnav.params import DeadReckoning

__all__ = ["ESTIMATORS", "DeadReckoner", "place_vector", "oracle_vector", "dead_reckon", "odometry_vector",
           "vector_error"]

#: The estimators, as the results table names them.
ESTIMATORS = ("oracle", "odometry", "place", "readout", "untrained")


def _xy(a, name: str) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.shape[-1:] != (2,):
        raise GridnavError(f"expected {name} of shape (..., 2) in metres, got shape {a.shape}")
    return a


def place_vector(decoded_now, decoded_at_goal) -> np.ndarray:
    """``place``: the network's decoded position at the goal minus its decoded position now.

    Parameters
    ----------
    decoded_now : array of shape (..., 2), metres
        Decoded position (mean of the top-k place-cell centres) at this step.
    decoded_at_goal : array of shape (..., 2), metres
        The decoded position stored when the robot was at the goal.

    Returns
    -------
    numpy.ndarray of shape (..., 2), metres
    """
    return _xy(decoded_at_goal, "decoded_at_goal") - _xy(decoded_now, "decoded_now")


def oracle_vector(true_now, true_goal) -> np.ndarray:
    """``oracle``: the true goal vector, ``true_goal − true_now`` (..., 2) m."""
    return _xy(true_goal, "true_goal") - _xy(true_now, "true_now")


def dead_reckon(init_pos, init_hd, lin_vel, yaw_rate, params: DeadReckoning) -> tuple[np.ndarray, np.ndarray]:
    """Poses after each step, integrated from velocities as trajgen's odometry does.

    Each step turns by ``ω·dt`` and moves ``v·dt`` along the mid-step heading ``θ + ω·dt/2`` (the chord of a
    constant-curvature arc, exact for trajgen's kinematic robot).

    Parameters
    ----------
    init_pos : array of shape (..., 2), metres
        Start position (true).
    init_hd : array of shape (...,), radians
        Start heading (true).
    lin_vel : array of shape (..., T), m/s
        Forward speed of each step (odometry: ``odom_lin_vel``; clean: ``lin_vel``).
    yaw_rate : array of shape (..., T), rad/s
        Mean yaw rate of each step.
    params : DeadReckoning

    Returns
    -------
    positions : numpy.ndarray of shape (..., T, 2), metres
    headings : numpy.ndarray of shape (..., T), radians, wrapped to [−π, π)
    """
    dt = params.dt_s
    p0 = _xy(init_pos, "init_pos")
    v = np.asarray(lin_vel, dtype=np.float64)
    w = np.asarray(yaw_rate, dtype=np.float64)
    if v.shape != w.shape or v.shape[:-1] != p0.shape[:-1]:
        raise GridnavError(f"expected lin_vel and yaw_rate of shape (..., T) matching init_pos {p0.shape}, got "
                           f"{v.shape} and {w.shape}")
    hd = np.asarray(init_hd, dtype=np.float64)[..., None] + np.cumsum(w * dt, axis=-1)
    mid = hd - w * dt / 2
    step = np.stack([np.cos(mid), np.sin(mid)], axis=-1) * (v * dt)[..., None]
    pos = p0[..., None, :] + np.cumsum(step, axis=-2)
    return pos, (hd + np.pi) % (2 * np.pi) - np.pi


class DeadReckoner:
    """:func:`dead_reckon` one step at a time (the ``odometry`` estimator online); ``pos`` (2,) m, ``hd`` rad."""

    def __init__(self, position, heading: float, params: DeadReckoning):
        self.pos = np.array(position, dtype=np.float64).reshape(2)
        self.hd = float(heading)
        self.dt_s = params.dt_s

    def step(self, lin_vel: float, yaw_rate: float) -> None:
        """Advance by one step of (noisy) forward speed (m/s) and yaw rate (rad/s)."""
        mid = self.hd + yaw_rate * self.dt_s / 2
        self.pos = self.pos + lin_vel * self.dt_s * np.array([np.cos(mid), np.sin(mid)])
        self.hd = self.hd + yaw_rate * self.dt_s

    def copy(self) -> DeadReckoner:
        twin = DeadReckoner.__new__(DeadReckoner)
        twin.pos, twin.hd, twin.dt_s = self.pos.copy(), self.hd, self.dt_s
        return twin


def odometry_vector(reckoned_now, reckoned_at_goal) -> np.ndarray:
    """``odometry``: the dead-reckoned position at the goal minus the dead-reckoned position now (..., 2) m."""
    return _xy(reckoned_at_goal, "reckoned_at_goal") - _xy(reckoned_now, "reckoned_now")


def vector_error(estimate, truth) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Errors of goal vectors against the true ones, each (...,).

    Returns
    -------
    distance : numpy.ndarray, metres
        ``‖estimate − truth‖``.
    angle : numpy.ndarray, radians
        Signed angle from ``truth`` to ``estimate`` in (−π, π] (0 where either is the zero vector).
    length : numpy.ndarray, metres
        ``‖estimate‖ − ‖truth‖``.
    """
    e, t = _xy(estimate, "estimate"), _xy(truth, "truth")
    cross = t[..., 0] * e[..., 1] - t[..., 1] * e[..., 0]
    dot = (t * e).sum(-1)
    return np.linalg.norm(e - t, axis=-1), np.arctan2(cross, dot), np.linalg.norm(e, axis=-1) - np.linalg.norm(t, axis=-1)
