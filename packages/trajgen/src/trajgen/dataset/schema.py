"""Field names, dtypes and shapes of the dataset schema (datasets/FORMAT.md), and its versions."""

from __future__ import annotations

#: The newest schema: 2 adds the arena ``geometry`` that a reader needs when the arena is not its bounding box.
SCHEMA_VERSION = 2
#: The versions trajgen writes and reads: 1 for an arena that is its bounding box (a square or a rectangle with
#: nothing inside), so that such datasets stay byte for byte what they were; 2 for every other arena, so that a
#: reader that knows only version 1 (and would take the bounding box for the arena) refuses it.
READABLE_SCHEMA_VERSIONS = (1, 2)


def schema_version_for(arena_is_its_box: bool) -> int:
    """The schema version of a dataset whose arena is (True) or is not (False) its bounding box."""
    return 1 if arena_is_its_box else 2

# (name, dtype, shape with "T" for the number of steps)
CORE_FIELDS: tuple[tuple[str, str, tuple], ...] = (
    ("traj_id", "int64", ()),
    ("init_pos", "float32", (2,)),
    ("init_hd", "float32", ()),
    ("target_pos", "float32", ("T", 2)),
    ("target_hd", "float32", ("T",)),
    ("lin_vel", "float32", ("T",)),
    ("ang_vel", "float32", ("T",)),
    ("ego_vel", "float32", ("T", 3)),
    ("action", "int8", ("T",)),
    ("cmd_ang", "float32", ("T",)),
)

NOISE_FIELDS: tuple[tuple[str, str, tuple], ...] = (
    ("odom_pos", "float32", ("T", 2)),
    ("odom_hd", "float32", ("T",)),
    ("odom_lin_vel", "float32", ("T",)),
    ("odom_ang_vel", "float32", ("T",)),
    ("odom_ego_vel", "float32", ("T", 3)),
)

LATENCY_FIELDS: tuple[tuple[str, str, tuple], ...] = (("applied_cmd_ang", "float32", ("T",)),)


def field_specs(*, noise: bool, latency: bool) -> dict[str, dict]:
    """Field name → ``{"dtype": str, "shape": list}`` (``"T"`` stands for the number of steps)."""
    fields = CORE_FIELDS + (NOISE_FIELDS if noise else ()) + (LATENCY_FIELDS if latency else ())
    return {name: {"dtype": dtype, "shape": list(shape)} for name, dtype, shape in fields}


def concrete_shape(shape: list, n_steps: int) -> tuple[int, ...]:
    return tuple(n_steps if s == "T" else int(s) for s in shape)
