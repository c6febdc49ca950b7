"""trajgen: Clearpath Husky trajectories in a walled square, as sharded, checksummed datasets.

Importing the package registers the Gymnasium ids ``trajgen/HuskySquare-v0``, ``trajgen/HuskyCircle-v0``,
``trajgen/HuskyRectangle-v0`` and ``trajgen/HuskyObstacles-v0`` (see :data:`ARENAS`).
"""

from importlib.metadata import PackageNotFoundError, version

import gymnasium

from trajgen.config import (
    ArenaConfig,
    EnvConfig,
    GenerationConfig,
    InnerWallConfig,
    NoiseConfig,
    ObstacleConfig,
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
    SourceError,
    TrajgenError,
    WorkerError,
)
from trajgen.policy import WallAvoidingRandomPolicy

try:
    __version__ = version("trajgen")
except PackageNotFoundError:  # running from a source tree without installing
    __version__ = "0.0.0"

ENV_ID = "trajgen/HuskySquare-v0"

#: The registered arenas: id -> the ``arena`` keyword it stands for (``gymnasium.make(id, arena=...)`` replaces it).
#: The circle and the rectangle have the area of the 6.4 m square (40.96 m²); the obstacles are two 0.6 m boxes
#: and two 0.3 m-radius cylinders at (±1.6, ±1.6) m in that square.
ARENAS: dict[str, dict] = {
    ENV_ID: {},
    "trajgen/HuskyCircle-v0": {"shape": "circle", "side_m": 7.2219},
    "trajgen/HuskyRectangle-v0": {"shape": "rectangle", "width_m": 8.0, "height_m": 5.12},
    "trajgen/HuskyObstacles-v0": {"obstacles": [
        {"kind": "box", "centre": [1.6, 1.6], "size_m": [0.6, 0.6]},
        {"kind": "cylinder", "centre": [-1.6, 1.6], "radius_m": 0.3},
        {"kind": "cylinder", "centre": [1.6, -1.6], "radius_m": 0.3},
        {"kind": "box", "centre": [-1.6, -1.6], "size_m": [0.6, 0.6], "yaw_rad": 0.7853981634},
    ]},
}

for _id, _arena in ARENAS.items():
    if _id not in gymnasium.registry:
        gymnasium.register(
            id=_id,
            entry_point="trajgen.env:HuskySquareEnv",
            # the env truncates itself after config.n_steps, so a TimeLimit here could only disagree with it
            max_episode_steps=None,
            nondeterministic=False,
            kwargs={"arena": _arena} if _arena else {},
        )

__all__ = [
    "ARENAS",
    "ENV_ID",
    "ArenaConfig",
    "ConfigError",
    "DatasetError",
    "EnvConfig",
    "GenerationConfig",
    "InnerWallConfig",
    "InputError",
    "Interrupted",
    "LockHeldError",
    "NoSpaceError",
    "NoiseConfig",
    "ObstacleConfig",
    "PhysicsConfig",
    "PolicyConfig",
    "RobotConfig",
    "RuntimeFailure",
    "SourceError",
    "TrajgenError",
    "WallAvoidingRandomPolicy",
    "WorkerError",
    "__version__",
]
