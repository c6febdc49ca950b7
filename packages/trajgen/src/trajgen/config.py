"""Typed, frozen configuration of the arena, robot, physics, policy, noise and dataset generation.

Every parameter carries its SI unit in its name or its comment. Building a config from a mapping with
an unknown key raises :class:`~trajgen.errors.ConfigError`; a typo is never silently ignored.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Any, Literal, TypeVar, overload

from trajgen.errors import ConfigError

if TYPE_CHECKING:
    import numpy as np
    from _typeshed import DataclassInstance

    D = TypeVar("D", bound=DataclassInstance)

#: Angular-velocity command of each of the 7 steering actions (rad/s): −2.25 + 0.75·k, k = 0 … 6.
N_ACTIONS = 7


@overload
def action_to_cmd_ang(action: int) -> float: ...
@overload
def action_to_cmd_ang(action: np.ndarray) -> np.ndarray: ...
def action_to_cmd_ang(action: int | np.ndarray) -> float | np.ndarray:
    """Commanded angular velocity (rad/s) of steering action(s) ``action`` ∈ {0 … 6}."""
    return -2.25 + 0.75 * action


ArenaShape = Literal["square", "rectangle", "circle", "polygon"]
ObstacleKind = Literal["box", "cylinder"]
Point = tuple[float, float]


@dataclass(frozen=True)
class InnerWallConfig:
    """A straight wall inside the arena: a box from ``start`` to ``end`` (m), ``thickness_m`` thick."""

    start: Point = (0.0, 0.0)  # one end of the wall's centre line (m)
    end: Point = (1.0, 0.0)  # the other end (m)
    thickness_m: float = 0.1

    def __post_init__(self) -> None:
        _check_types(self)
        _positive(self, "thickness_m")
        if math.dist(self.start, self.end) <= 0:
            raise ConfigError(f"inner wall: expected two different ends, got start = end = {list(self.start)}")


@dataclass(frozen=True)
class ObstacleConfig:
    """A box (``size_m`` = length along the yawed x axis, width) or a cylinder (``radius_m``) standing at ``centre``."""

    kind: ObstacleKind = "box"
    centre: Point = (0.0, 0.0)  # (m)
    size_m: Point = (0.5, 0.5)  # box length and width (m); unused for a cylinder
    radius_m: float = 0.25  # cylinder radius (m); unused for a box
    yaw_rad: float = 0.0  # box orientation, counter-clockwise from +x

    def __post_init__(self) -> None:
        _check_types(self)
        if self.kind not in ("box", "cylinder"):
            raise ConfigError(f"obstacle kind: expected 'box' or 'cylinder', got {self.kind!r}")
        _positive(self, "radius_m")
        if not min(self.size_m) > 0:
            raise ConfigError(f"obstacle size_m: expected two positive lengths (m), got {list(self.size_m)}")


@dataclass(frozen=True)
class ArenaConfig:
    """The walled arena the robot drives in, centred on the origin for the built-in shapes.

    ``square`` is [−side_m/2, side_m/2]²; ``rectangle`` is ``width_m`` × ``height_m``; ``circle`` has diameter
    ``side_m`` and is built as the regular ``circle_segments``-gon whose sides touch that circle; ``polygon``
    has the counter-clockwise (or clockwise) ``vertices``. Inner walls and obstacles stand inside it. The walls
    are boxes standing just outside the boundary; every body is static. :mod:`trajgen.arena` turns this into
    the geometry that the backends, the policy and the dataset's readers share.
    """

    side_m: float = 6.4  # side of a square, diameter of a circle (m)
    wall_thickness_m: float = 0.2
    wall_height_m: float = 0.5
    shape: ArenaShape = "square"
    width_m: float = 0.0  # rectangle: extent along x (m)
    height_m: float = 0.0  # rectangle: extent along y (m)
    vertices: tuple[Point, ...] = ()  # polygon: its corners (m), at least 3, first not repeated
    circle_segments: int = 64  # circle: sides of the polygon that stands for it
    walls: tuple[InnerWallConfig, ...] = ()
    obstacles: tuple[ObstacleConfig, ...] = ()

    def __post_init__(self) -> None:
        _check_types(self)
        _positive(self, "side_m", "wall_thickness_m", "wall_height_m")
        if self.shape not in ("square", "rectangle", "circle", "polygon"):
            raise ConfigError(f"arena.shape: expected square, rectangle, circle or polygon, got {self.shape!r}")
        if self.shape == "rectangle" and not (self.width_m > 0 and self.height_m > 0):
            raise ConfigError(
                f"arena: a rectangle needs width_m and height_m > 0 (m), got {self.width_m} and {self.height_m}"
            )
        if self.shape == "polygon" and len(self.vertices) < 3:
            raise ConfigError(f"arena: a polygon needs at least 3 vertices [[x, y], ...], got {len(self.vertices)}")
        if self.shape == "circle" and (self.circle_segments < 8 or self.circle_segments % 4):
            raise ConfigError(f"arena.circle_segments: expected a multiple of 4, at least 8, got {self.circle_segments}")

    @property
    def is_plain_square(self) -> bool:
        """The original arena: a square with nothing inside, on the code paths that were recorded byte for byte."""
        return self.shape == "square" and not self.walls and not self.obstacles

    @property
    def is_its_box(self) -> bool:
        """Whether the arena is its bounding box: a square or a rectangle with nothing inside (schema version 1)."""
        return self.shape in ("square", "rectangle") and not self.walls and not self.obstacles

    @property
    def half_m(self) -> float:
        """Half of the larger side of the arena's bounding box (m); for a square, half its side."""
        (x0, x1), (y0, y1) = self.extent
        return max(x1 - x0, y1 - y0) / 2

    @property
    def extent(self) -> tuple[Point, Point]:
        """Bounding box ((xmin, xmax), (ymin, ymax)) of the boundary (m)."""
        if self.shape in ("square", "circle"):
            h = self.side_m / 2
            return (-h, h), (-h, h)
        if self.shape == "rectangle":
            return (-self.width_m / 2, self.width_m / 2), (-self.height_m / 2, self.height_m / 2)
        xs, ys = [v[0] for v in self.vertices], [v[1] for v in self.vertices]
        return (min(xs), max(xs)), (min(ys), max(ys))


@dataclass(frozen=True)
class RobotConfig:
    """The Clearpath Husky and how it is driven.

    The Husky's published limits are 1.0 m/s forward and 2.0 rad/s yaw (``husky_control/config/control.yaml``).
    The default forward speed of 0.5 m/s is half the top speed, so the robot can also turn at full rate; a
    100-step trajectory at the default control period covers 10 m, 1.6 arena sides (see docs/trajgen.md).
    """

    forward_speed_mps: float = 0.5  # commanded forward speed, constant (m/s)
    wheel_radius_m: float = 0.17775  # from the URDF
    track_m: float = 0.5708  # lateral distance between the wheel centres, from the URDF
    # Skid-steer wheels slip sideways, so a turn needs a larger wheel-speed difference than the geometric track
    # predicts; ROS's diff_drive_controller for the Husky uses this multiplier (husky_control/control.yaml).
    wheel_separation_multiplier: float = 1.875
    # Gains of the yaw-rate PI loop run at the physics rate (feed-forward + feedback on the measured yaw rate);
    # set both to 0 for the open-loop drive.
    yaw_kp: float = 2.0  # (dimensionless) wheel yaw-command correction per rad/s of yaw-rate error
    yaw_ki: float = 20.0  # (1/s) integral gain
    max_wheel_torque_nm: float = 50.0  # velocity-control motor torque limit per wheel (N·m)
    half_length_m: float = 0.5037  # half of the chassis collision box length
    half_width_m: float = 0.2855  # half of the chassis collision box width

    def __post_init__(self) -> None:
        _check_types(self)
        _positive(self, "wheel_radius_m", "track_m", "wheel_separation_multiplier", "max_wheel_torque_nm")
        if self.forward_speed_mps < 0:
            raise ConfigError(f"robot.forward_speed_mps: expected >= 0 m/s, got {self.forward_speed_mps}")


@dataclass(frozen=True)
class PhysicsConfig:
    """pybullet engine settings. Defaults are chosen for speed and validated against a 1/240 s reference."""

    timestep_s: float = 1 / 30  # physics step (s); pybullet's own default is 1/240
    solver_iterations: int = 5  # constraint-solver iterations per step; pybullet's default is 50
    merge_fixed_links: bool = True  # URDF_MERGE_FIXED_LINKS: fewer bodies, same collision shapes
    gravity_mps2: float = 9.81

    def __post_init__(self) -> None:
        _check_types(self)
        _positive(self, "timestep_s", "solver_iterations", "gravity_mps2")


@dataclass(frozen=True)
class PolicyConfig:
    """Uniform random steering with a last-moment wall override.

    Each step draws one of the 7 actions uniformly. Only if the step would bring the robot centre within
    ``margin_m`` of a wall does the override pick, among the actions, the one whose ``lookahead_steps``-step
    kinematic prediction stays farthest from the walls.
    """

    # Chosen by measured occupancy CV (docs/trajgen.md): 0.5 m is the chassis half-length, so the bumper
    # cannot reach a wall head-on; a 6-step look-ahead keeps the robot off the walls without emptying the border.
    margin_m: float = 0.5  # distance of the robot centre from a wall that triggers the override (m)
    lookahead_steps: int = 6  # control steps of constant action used to rank the actions
    yaw_gain: float = 1.0  # achieved / commanded yaw rate assumed by the prediction

    def __post_init__(self) -> None:
        _check_types(self)
        _positive(self, "lookahead_steps", "yaw_gain")
        if self.margin_m < 0:
            raise ConfigError(f"policy.margin_m: expected >= 0 m, got {self.margin_m}")


@dataclass(frozen=True)
class NoiseConfig:
    """Odometry noise (``enabled``) and actuation latency (``latency_steps`` > 0), both off by default.

    Odometry noise follows the velocity motion model: the reported forward speed and yaw rate get zero-mean
    Gaussian noise whose standard deviation grows with the true speed and yaw rate, plus a constant floor.
    Latency delays each steering command by ``latency_steps`` control periods (a FIFO), as a ROS controller fed
    through a queue would. The clean ground truth is always kept; noisy values go to ``odom_*`` fields.
    """

    enabled: bool = False
    lin_vel_rel_std: float = 0.05  # std of forward-speed noise per unit speed (dimensionless)
    lin_vel_std_mps: float = 0.005  # std floor of forward-speed noise (m/s)
    ang_vel_rel_std: float = 0.05  # std of yaw-rate noise per unit yaw rate (dimensionless)
    ang_vel_std_radps: float = 0.01  # std floor of yaw-rate noise (rad/s)
    latency_steps: int = 0  # control periods between a command and its effect

    def __post_init__(self) -> None:
        _check_types(self)
        for name in ("lin_vel_rel_std", "lin_vel_std_mps", "ang_vel_rel_std", "ang_vel_std_radps", "latency_steps"):
            if getattr(self, name) < 0:
                raise ConfigError(f"noise.{name}: expected >= 0, got {getattr(self, name)}")


Backend = Literal["physics", "kinematic"]
StartRegion = Literal["centre", "free"]
Format = Literal["parquet", "hdf5"]


@dataclass(frozen=True)
class EnvConfig:
    """Everything that defines one episode: arena, robot, physics, policy, noise, control period, length."""

    backend: Backend = "physics"
    dt_s: float = 0.2  # control period: each action is held this long; the dataset's dt (s)
    n_steps: int = 100  # T, steps per trajectory
    start_half_width_m: float = 1.05  # start positions are uniform in the central 2.1 × 2.1 m square
    # "centre": that square (within the free area, away from obstacles); "free": anywhere in the free area
    # where the robot fits whatever its heading
    start_region: StartRegion = "centre"
    arena: ArenaConfig = field(default_factory=ArenaConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    noise: NoiseConfig = field(default_factory=NoiseConfig)

    def __post_init__(self) -> None:
        _check_types(self)
        if self.backend not in ("physics", "kinematic"):
            raise ConfigError(f"backend: expected 'physics' or 'kinematic', got {self.backend!r}")
        _positive(self, "dt_s", "n_steps", "start_half_width_m")
        ratio = self.dt_s / self.physics.timestep_s
        if self.backend == "physics" and (round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-6 * ratio):
            # otherwise the simulated period would differ from the dt written to the dataset
            raise ConfigError(
                f"dt_s: expected a whole multiple of physics.timestep_s, got dt_s={self.dt_s} and "
                f"timestep_s={self.physics.timestep_s} (ratio {ratio:.4g}); pick a timestep dt_s/k for a whole k"
            )
        if self.start_region not in ("centre", "free"):
            raise ConfigError(f"start_region: expected 'centre' or 'free', got {self.start_region!r}")
        if self.arena.shape == "square" and self.arena.half_m <= self.robot.half_length_m:
            raise ConfigError(
                f"arena: too small for the robot: a {self.arena.side_m:g} m square leaves no point "
                f"{self.robot.half_length_m:.3f} m (the Husky's half-length) from every wall; use side_m > "
                f"{2 * self.robot.half_length_m:.3f} m"
            )
        if not self.arena.is_plain_square or self.start_region == "free":
            # the geometry checks (a simple polygon, obstacles inside, room for the robot and for its starts)
            from trajgen.arena import ArenaGeometry

            ArenaGeometry.of(self)
            step = self.robot.forward_speed_mps * self.dt_s
            if not self.arena.is_plain_square and step >= self.robot.half_width_m:
                # from half a body width off a face, a shorter step cannot reach the face: the kinematic robot
                # never jumps a thin wall (or a thin notch of a polygon) in one step
                raise ConfigError(
                    f"robot.forward_speed_mps × dt_s: expected a step shorter than {self.robot.half_width_m:.4f} m "
                    f"(the robot's half-width) in this arena, got {step:.3f} m; lower the speed or dt_s"
                )
            return
        if self.start_half_width_m >= self.arena.half_m - self.robot.half_length_m:
            raise ConfigError(
                f"start_half_width_m: expected < {self.arena.half_m - self.robot.half_length_m:.3f} m so the robot "
                f"starts inside the arena, got {self.start_half_width_m}"
            )

    @property
    def substeps(self) -> int:
        """Physics steps per control period."""
        return max(1, round(self.dt_s / self.physics.timestep_s))


@dataclass(frozen=True)
class GenerationConfig:
    """A whole dataset: the episode config plus sharding, split, seed and file format."""

    env: EnvConfig = field(default_factory=EnvConfig)
    n_shards: int = 100
    per_shard: int = 100  # trajectories per shard
    train_fraction: float = 0.7
    seed: int = 0
    format: Format = "parquet"
    dataset_version: str = "1.0.0"
    coverage_bins: int = 16

    def __post_init__(self) -> None:
        _check_types(self)
        _positive(self, "n_shards", "per_shard", "coverage_bins")
        if not 0.0 <= self.train_fraction <= 1.0:
            raise ConfigError(f"train_fraction: expected a value in [0, 1], got {self.train_fraction}")
        if self.format not in ("parquet", "hdf5"):
            raise ConfigError(f"format: expected 'parquet' or 'hdf5', got {self.format!r}")
        if self.seed < 0:
            raise ConfigError(f"seed: expected a non-negative integer, got {self.seed!r}")
        n_train = self.n_train_shards
        if 0 < self.train_fraction < 1 and n_train in (0, self.n_shards):
            empty = "eval" if n_train else "train"
            raise ConfigError(
                f"train_fraction: {self.train_fraction} of {self.n_shards} shards leaves the {empty} split empty; "
                "use more shards or a fraction of 0 or 1 for a single split"
            )

    @property
    def n_train_shards(self) -> int:
        """Shards in the train split: n_shards · train_fraction rounded half up (70 of 100 by default)."""
        return int(self.n_shards * self.train_fraction + 0.5)

    def to_dict(self) -> dict[str, Any]:
        """The config as plain JSON values (lists, not tuples), as written to the manifest."""
        return json.loads(json.dumps(dataclasses.asdict(self)))

    def content_hash(self) -> str:
        """sha256 of everything that determines the shards' bytes (not the format-independent version label)."""
        d = self.to_dict()
        d.pop("dataset_version")
        d.pop("coverage_bins")
        # Keys added after the first datasets were made are left out at their defaults, so that a dataset begun
        # before them keeps its hash and still resumes.
        for section, defaults in ((d["env"], _ADDED_ENV), (d["env"]["arena"], _ADDED_ARENA)):
            for key, value in defaults.items():
                if section.get(key) == value:
                    section.pop(key)
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()


_ADDED_ARENA: dict[str, Any] = {"shape": "square", "width_m": 0.0, "height_m": 0.0, "vertices": [],
                                 "circle_segments": 64, "walls": [], "obstacles": []}
_ADDED_ENV: dict[str, Any] = {"start_region": "centre"}


def from_dict(cls: type[D], data: Mapping[str, Any] | None, *, path: str = "") -> D:
    """Build the dataclass ``cls`` from a (nested) mapping; unknown keys raise :class:`ConfigError`."""
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ConfigError(f"config section {path.rstrip('.') or cls.__name__}: expected a mapping, got {data!r}")
    data = dict(data)
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ConfigError(
            f"unknown config key(s) {', '.join(path + k for k in unknown)}; expected one of: "
            f"{', '.join(path + k for k in known)}"
        )
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        f = known[name]
        section = f.default_factory  # the class of a nested section, else MISSING
        if isinstance(section, type) and dataclasses.is_dataclass(section):
            kwargs[name] = from_dict(section, value, path=f"{path}{name}.")
        else:
            kwargs[name] = value
    try:
        return cls(**kwargs)
    except TypeError as exc:  # wrong type of value for a nested section
        raise ConfigError(f"invalid config for {path or cls.__name__}: {exc}") from None


def replace_path(cfg: D, dotted: str, value: Any, *, _prefix: str = "") -> D:
    """Return a copy of ``cfg`` with the field at ``dotted`` (e.g. ``"env.robot.forward_speed_mps"``) replaced."""
    head, _, rest = dotted.partition(".")
    names = [f.name for f in fields(cfg)]
    if head not in names:
        raise ConfigError(
            f"unknown config key {_prefix + dotted!r}; expected one of: {', '.join(_prefix + n for n in names)}"
        )
    if rest:
        sub = getattr(cfg, head)
        if not dataclasses.is_dataclass(sub) or isinstance(sub, type):
            raise ConfigError(f"config key {_prefix + head!r} is a value, not a section")
        return dataclasses.replace(cfg, **{head: replace_path(sub, rest, value, _prefix=f"{_prefix}{head}.")})
    section = next(f for f in fields(cfg) if f.name == head).default_factory
    if isinstance(value, Mapping) and isinstance(section, type) and dataclasses.is_dataclass(section):
        value = from_dict(section, value, path=f"{_prefix}{head}.")  # a whole section given as a mapping
    return dataclasses.replace(cfg, **{head: value})


_SCALARS: dict[str, tuple[type[Any], ...]] = {
    "float": (int, float), "int": (int,), "bool": (bool,), "str": (str,), "Backend": (str,), "Format": (str,),
    "ArenaShape": (str,), "ObstacleKind": (str,), "StartRegion": (str,),
}
#: Tuple-valued fields: their annotation -> what each element is ("Point" or a section class name).
_TUPLES = {"tuple[Point, ...]": "Point", "tuple[InnerWallConfig, ...]": "InnerWallConfig",
           "tuple[ObstacleConfig, ...]": "ObstacleConfig"}


def _point(value: Any, where: str) -> Point:
    """``value`` as an (x, y) tuple of finite floats, or ConfigError."""
    if (isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__len__") or len(value) != 2
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)):
        raise ConfigError(f"{where}: expected a point [x, y] of two finite numbers (m), got {value!r}")
    return float(value[0]), float(value[1])


def _elements(value: Any, kind: str, where: str) -> tuple[Any, ...]:
    """A tuple-valued field's value as a tuple of points or of built sections (mappings are built)."""
    if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__iter__"):
        raise ConfigError(f"{where}: expected a list, got {value!r}")
    out: list[Any] = []
    for i, item in enumerate(value):
        if kind == "Point":
            out.append(_point(item, f"{where}[{i}]"))
            continue
        cls = {"InnerWallConfig": InnerWallConfig, "ObstacleConfig": ObstacleConfig}[kind]
        out.append(item if isinstance(item, cls) else from_dict(cls, item, path=f"{where}[{i}]."))
    return tuple(out)


def _check_types(obj: DataclassInstance) -> None:
    """Raise ConfigError unless every field has its annotated type (floats finite; ints and floats not bools)."""
    for f in fields(obj):
        value = getattr(obj, f.name)
        where = f"{type(obj).__name__}.{f.name}"
        annotation = str(f.type)  # as written: this module's annotations are strings (``from __future__``)
        if annotation == "Point":
            object.__setattr__(obj, f.name, _point(value, where))
            continue
        if annotation in _TUPLES:
            object.__setattr__(obj, f.name, _elements(value, _TUPLES[annotation], where))
            continue
        kinds = _SCALARS.get(annotation)
        if kinds is None:  # a nested section
            if not dataclasses.is_dataclass(value) or type(value).__name__ != annotation:
                raise ConfigError(f"{where}: expected a section (a mapping of its keys), got {value!r}")
            continue
        if not isinstance(value, kinds) or (annotation != "bool" and isinstance(value, bool)):
            wanted = {"float": "a number", "int": "an integer", "bool": "true or false"}.get(annotation, "a string")
            raise ConfigError(f"{where}: expected {wanted}, got {value!r}")
        if annotation == "float":
            if not math.isfinite(value):
                raise ConfigError(f"{where}: expected a finite number, got {value!r}")
            object.__setattr__(obj, f.name, float(value))  # one type in the hash, whatever the input


def _positive(obj: DataclassInstance, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not value > 0:
            raise ConfigError(f"{type(obj).__name__}.{name}: expected a positive value, got {value!r}")
