"""trajgen: Clearpath Husky trajectories in a walled square, as sharded, checksummed datasets.

Importing the package registers the Gymnasium id ``trajgen/HuskySquare-v0``.
"""

from importlib.metadata import PackageNotFoundError, version

import gymnasium

from trajgen.config import (
    ArenaConfig,
    EnvConfig,
    GenerationConfig,
    NoiseConfig,
    PhysicsConfig,
    PolicyConfig,
    RobotConfig,
)
from trajgen.errors import (
    ConfigError,
    DatasetError,
    InputError,
    Interrupted,
    LockHeldError,
    NoSpaceError,
    RuntimeFailure,
    TrajgenError,
    WorkerError,
)
from trajgen.policy import WallAvoidingRandomPolicy

try:
    __version__ = version("trajgen")
except PackageNotFoundError:  # running from a source tree without installing
    __version__ = "0.0.0"

ENV_ID = "trajgen/HuskySquare-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID,
        entry_point="trajgen.env:HuskySquareEnv",
        # the env truncates itself after config.n_steps, so a TimeLimit here could only disagree with it
        max_episode_steps=None,
        nondeterministic=False,
    )

__all__ = [
    "ENV_ID",
    "ArenaConfig",
    "ConfigError",
    "DatasetError",
    "EnvConfig",
    "GenerationConfig",
    "InputError",
    "Interrupted",
    "LockHeldError",
    "NoSpaceError",
    "NoiseConfig",
    "PhysicsConfig",
    "PolicyConfig",
    "RobotConfig",
    "RuntimeFailure",
    "TrajgenError",
    "WallAvoidingRandomPolicy",
    "WorkerError",
    "__version__",
]
