"""The arena of an imported dataset: the path's bounding box plus a margin, a given rectangle or square, or an
arena file as in ``trajgen generate`` (any shape, inner walls, obstacles)."""

from __future__ import annotations

import numpy as np

from trajgen.arena import inside
from trajgen.config import ArenaConfig, EnvConfig, GenerationConfig, RobotConfig, from_dict
from trajgen.errors import ConfigError, SourceError
from trajgen.importing.options import ImportOptions


def arena_for(opts: ImportOptions, positions: np.ndarray) -> ArenaConfig:
    """The arena of ``opts`` for the resampled ``positions`` (n, 2) m; SourceError if a position lies outside it.

    ``bbox``: the polygon of the bounding box of ``positions`` grown by ``margin_m`` on every side (in the log's
    own frame, wherever its origin is). ``WxH``: a rectangle, ``S``: a square, both centred on the origin of the
    log's frame. ``file``: ``opts.arena_config`` (the fields of :class:`~trajgen.config.ArenaConfig`).
    """
    if opts.arena == "file":
        arena = from_dict(ArenaConfig, opts.arena_config, path="arena")
    elif opts.arena == "bbox":
        (x0, y0), (x1, y1) = positions.min(axis=0) - opts.margin_m, positions.max(axis=0) + opts.margin_m
        if x1 - x0 <= 0 or y1 - y0 <= 0:
            raise ConfigError(f"--margin: expected a positive margin for a path that is a line or a point, got {opts.margin_m}")
        corners = ((x0, y0), (x1, y0), (x1, y1), (x0, y1))
        arena = ArenaConfig(shape="polygon", vertices=tuple((round(float(x), 6), round(float(y), 6)) for x, y in corners))
    else:
        try:
            sides = [float(v) for v in opts.arena.lower().replace("×", "x").split("x")]
        except ValueError:
            sides = []
        if len(sides) == 1 and sides[0] > 0:
            arena = ArenaConfig(shape="square", side_m=sides[0])
        elif len(sides) == 2 and min(sides) > 0:
            arena = ArenaConfig(shape="rectangle", width_m=sides[0], height_m=sides[1])
        else:
            raise ConfigError(f"--arena: expected bbox, a square's side S or a rectangle WxH in metres (e.g. 8x5), "
                              f"got {opts.arena!r}")
    from trajgen.arena import polygons_of

    boundary = polygons_of(arena)[0]
    z = positions[:, 0] + 1j * positions[:, 1]
    out = ~inside(boundary, z)
    if out.any():
        (ax0, ax1), (ay0, ay1) = arena.extent
        p = positions[int(np.argmax(out))]
        (px0, py0), (px1, py1) = positions.min(axis=0), positions.max(axis=0)
        raise SourceError(f"--arena: expected the path inside the arena x [{ax0:g}, {ax1:g}] m, y [{ay0:g}, {ay1:g}] m, "
                          f"got {int(out.sum())} position(s) outside, e.g. ({p[0]:.3f}, {p[1]:.3f}) m (the path spans "
                          f"x [{px0:.3f}, {px1:.3f}], y [{py0:.3f}, {py1:.3f}] m); use --arena bbox or a larger arena")
    return arena


def is_its_box(arena: ArenaConfig) -> bool:
    """Whether ``arena`` is its bounding box (schema version 1): a square, a rectangle, or an axis-aligned
    four-cornered polygon, with nothing inside."""
    if arena.is_its_box:
        return True
    if arena.shape != "polygon" or arena.walls or arena.obstacles or len(arena.vertices) != 4:
        return False
    (x0, x1), (y0, y1) = arena.extent
    return {(x, y) for x, y in arena.vertices} == {(x0, y0), (x1, y0), (x1, y1), (x0, y1)}


def generation_config(opts: ImportOptions, arena: ArenaConfig, *, n_shards: int, n_train_shards: int,
                      per_shard: int) -> GenerationConfig:
    """The ``config`` recorded in the manifest: the arena, dt, T, the shard layout and the format.

    Nothing is simulated: the backend is recorded as ``kinematic``, the commanded speed as 0 and the robot as
    a point that may reach the walls (``half_length_m`` 0), and ``start_region`` as ``free``; the manifest's
    ``backend`` is ``import`` and its ``source`` block says where the poses came from.
    """
    env = EnvConfig(backend="kinematic", dt_s=opts.dt_s, n_steps=opts.n_steps, start_region="free", arena=arena,
                    robot=RobotConfig(forward_speed_mps=0.0, half_length_m=0.0))
    return GenerationConfig(env=env, n_shards=n_shards, per_shard=per_shard,
                            train_fraction=n_train_shards / n_shards, format=opts.format)  # type: ignore[arg-type]
