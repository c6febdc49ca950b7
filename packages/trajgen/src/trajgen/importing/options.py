"""The parameters of one ``trajgen import``: a frozen dataclass, checked once, hashed to recognise a rerun."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass
from typing import Any

from trajgen.errors import ConfigError

KINDS = ("rosbag", "tum", "kitti", "csv", "npz")
PLANES = ("xy", "xz")


@dataclass(frozen=True)
class ImportOptions:
    """Everything that decides the bytes of an imported dataset (SI units).

    Attributes
    ----------
    kind : str
        ``rosbag``, ``tum``, ``kitti``, ``csv`` or ``npz``.
    dt_s : float
        Resampling period = the dataset's dt (s).
    n_steps : int
        T, steps per window.
    stride : int
        Steps between the starts of consecutive windows (``n_steps``: windows touch end to start).
    block_steps : int
        Length of the blocks of path assigned whole to train or eval (steps; 0: 10·T).
    plane : str
        ``xy`` (z up) or ``xz`` (camera frame: x right, y down, z forward; KITTI).
    gap_s : float
        Stamps further apart than this split the log (s); 0: automatic (the larger of 2·dt and 5 × the median
        interval of the log).
    min_speed_mps : float
        Below this speed a heading taken from the path tangent holds its last value (m/s).
    topic, odom_topic, tf : str
        ROS topics: the pose source, the odometry source; ``PARENT:CHILD`` frames of a tf pose source.
    columns : tuple of str
        CSV column names for t, x, y and optionally yaw.
    times_file : str
        KITTI: the file of stamps (s), one per pose row.
    arena : str
        ``bbox`` (the path's bounding box plus ``margin_m``), ``WxH`` (a rectangle centred on the origin, m) or
        ``S`` (a square of side S centred on the origin); ``file`` when ``arena_config`` comes from a file.
    arena_config : dict
        The ArenaConfig fields of an arena file (empty otherwise).
    margin_m : float
        Margin around the path's bounding box (m).
    train_fraction : float
        Share of the windows in train (0.7); whole blocks are assigned.
    per_shard : int
        Windows per shard at most.
    format : str
        ``parquet`` or ``hdf5``.
    name, licence : str
        The dataset's name and the source's licence (card and manifest).
    """

    kind: str
    dt_s: float = 0.2
    n_steps: int = 100
    stride: int = 0
    block_steps: int = 0
    plane: str = ""
    gap_s: float = 0.0
    min_speed_mps: float = 0.05
    topic: str = ""
    odom_topic: str = ""
    tf: str = ""
    columns: tuple[str, ...] = ("t", "x", "y", "yaw")
    times_file: str = ""
    arena: str = "bbox"
    arena_config: dict[str, Any] = dataclasses.field(default_factory=dict)
    margin_m: float = 0.5
    train_fraction: float = 0.7
    per_shard: int = 1000
    format: str = "parquet"
    name: str = ""
    licence: str = "unknown"

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ConfigError(f"--kind: expected one of {', '.join(KINDS)}, got {self.kind!r}")
        if self.plane and self.plane not in PLANES:
            raise ConfigError(f"--plane: expected xy or xz, got {self.plane!r}")
        if not self.dt_s > 0:
            raise ConfigError(f"--dt: expected a positive period in seconds, got {self.dt_s}")
        for key, flag in (("n_steps", "--steps"), ("per_shard", "--per-shard")):
            if getattr(self, key) < 1:
                raise ConfigError(f"{flag}: expected a positive integer, got {getattr(self, key)}")
        if self.stride < 0 or self.block_steps < 0:
            raise ConfigError(f"--stride and --block: expected positive step counts, got {self.stride} and {self.block_steps}")
        if self.block_steps and self.block_steps < self.n_steps:
            raise ConfigError(f"--block: expected at least --steps ({self.n_steps}) steps, got {self.block_steps}")
        if self.gap_s < 0 or self.min_speed_mps < 0 or self.margin_m < 0:
            raise ConfigError("--gap, --min-speed and --margin: expected values >= 0 (s, m/s, m), got "
                              f"{self.gap_s}, {self.min_speed_mps}, {self.margin_m}")
        if not 0.0 <= self.train_fraction <= 1.0:
            raise ConfigError(f"--train-fraction: expected a value in [0, 1], got {self.train_fraction}")
        if self.format not in ("parquet", "hdf5"):
            raise ConfigError(f"--format: expected parquet or hdf5, got {self.format!r}")
        if self.kind == "csv" and len(self.columns) not in (3, 4):
            raise ConfigError(f"--columns: expected 3 or 4 names (t,x,y[,yaw]), got {','.join(self.columns)!r}")
        if self.tf and (self.tf.count(":") != 1 or not all(self.tf.split(":"))):
            raise ConfigError(f"--tf: expected PARENT:CHILD frame names, e.g. map:base_link, got {self.tf!r}")
        if self.kind == "kitti" and not self.times_file:
            raise ConfigError("--times: expected the KITTI times file (one stamp in seconds per pose row) for "
                              "--kind kitti, got none")

    @property
    def the_plane(self) -> str:
        """The ground plane: as given, else ``xz`` for KITTI and ``xy`` for every other kind."""
        return self.plane or ("xz" if self.kind == "kitti" else "xy")

    @property
    def the_stride(self) -> int:
        return self.stride or self.n_steps

    @property
    def the_block(self) -> int:
        return self.block_steps or 10 * self.n_steps

    def to_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(dataclasses.asdict(self)))

    def content_hash(self, source_sha256: str) -> str:
        """sha256 of the options and the source file's sha256: what a rerun must match to resume."""
        d = {"options": self.to_dict(), "source_sha256": source_sha256}
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()
