"""Frozen parameters of the estimators."""

from __future__ import annotations

from dataclasses import dataclass

from gridnav.errors import GridnavError

__all__ = ["DeadReckoning"]


@dataclass(frozen=True)
class DeadReckoning:
    """Dead reckoning from odometry velocities (the ``odometry`` estimator).

    Attributes
    ----------
    dt_s : float
        Control period (s): one velocity sample per step.
    """

    dt_s: float

    def __post_init__(self) -> None:
        if not self.dt_s > 0:
            raise GridnavError(f"expected dt_s > 0 (s), got {self.dt_s}; pass the environment's control period")
