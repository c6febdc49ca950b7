"""Field names, dtypes and shapes of schema version 1 (datasets/FORMAT.md)."""

from __future__ import annotations

SCHEMA_VERSION = 1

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
