"""gridnav: a trained grid-cell network run online, one step at a time, and the goal vectors read from it.

The network arrives as the TorchScript file that ``slgcm-export --step-function`` writes (docs/step-function.md);
the environment by its Gymnasium id. gridnav imports none of trajgen, slgcm and gridstats.
"""

from __future__ import annotations

from gridnav.env import DEFAULT_ENV, ego_velocity, make_env, observed_velocity
from gridnav.errors import EnvError, GridnavError, StepFileError
from gridnav.estimators import (
    ESTIMATORS,
    dead_reckon,
    odometry_vector,
    oracle_vector,
    place_vector,
    vector_error,
)
from gridnav.online import Estimate, OnlineNetwork, network_input
from gridnav.params import DeadReckoning
from gridnav.stepfile import STEP_FORMAT, STEP_FORMAT_VERSION, StepMeta, load_step_function

__all__ = [
    "DEFAULT_ENV", "ESTIMATORS", "STEP_FORMAT", "STEP_FORMAT_VERSION", "DeadReckoning", "EnvError", "Estimate",
    "GridnavError", "OnlineNetwork", "StepFileError", "StepMeta", "dead_reckon", "ego_velocity",
    "load_step_function", "make_env", "network_input", "observed_velocity", "odometry_vector", "oracle_vector",
    "place_vector", "vector_error",
]
