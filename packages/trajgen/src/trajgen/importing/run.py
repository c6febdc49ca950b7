"""``trajgen import``: read a log, resample it, cut windows, split by block, write the dataset."""

from __future__ import annotations

from collections.abc import Callable
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import numpy as np

from trajgen.errors import SourceError, TrajgenError
from trajgen.importing.area import arena_for
from trajgen.importing.log import PoseLog
from trajgen.importing.options import ImportOptions
from trajgen.importing.resample import Stretch, auto_gap, resample
from trajgen.importing.windows import assign, blocks_of, window_index
from trajgen.importing.writer import source_sha256, write_dataset


def read_source(source: Path, opts: ImportOptions) -> tuple[PoseLog, PoseLog | None, dict[str, Any]]:
    """The pose source, the odometry source (ROS bags only) and facts for the ``source`` block."""
    from trajgen.importing import text

    plane = opts.the_plane
    if opts.kind == "rosbag":
        from trajgen.importing.rosbag import read_bag

        return read_bag(source, topic=opts.topic, odom_topic=opts.odom_topic, tf=opts.tf, plane=plane)
    if opts.topic or opts.odom_topic or opts.tf:
        raise SourceError(f"--topic, --odom-topic and --tf: expected only with --kind rosbag, got --kind {opts.kind}")
    if opts.kind == "tum":
        log = text.read_tum(source, plane)
    elif opts.kind == "kitti":
        log = text.read_kitti(source, Path(opts.times_file), plane)
    elif opts.kind == "csv":
        log = text.read_csv(source, opts.columns)
    else:
        log = text.read_npz(source)
    facts: dict[str, Any] = {}
    if opts.kind == "csv":
        facts["columns"] = list(opts.columns)
    if opts.kind == "kitti":
        facts["times_file"] = Path(opts.times_file).name
    return log, None, facts


def prepare(source: Path, opts: ImportOptions) -> tuple[list[Stretch], dict[str, Any], PoseLog]:
    """Read and resample ``source``: the stretches, the source facts and the (checked) pose log."""
    source = Path(source)
    if not source.exists():
        raise SourceError(f"cannot read {source} (no such file); check the path")
    try:
        log, odom, facts = read_source(source, opts)
    except (TrajgenError, KeyboardInterrupt, MemoryError):
        raise
    except Exception as exc:  # a third-party parser meeting bytes it was not made for: one line, not a traceback
        detail = str(exc).splitlines()[0] if str(exc) else ""
        raise SourceError(f"cannot read {source} as {opts.kind} ({type(exc).__name__}: {detail[:200]})") from None
    log = log.checked()
    odom = odom.checked() if odom is not None else None
    gap = opts.gap_s or auto_gap(log.t, opts.dt_s)
    stretches = resample(log, opts.dt_s, gap, min_speed=opts.min_speed_mps, odom=odom)
    facts.update({"gap_s": gap, "n_poses": len(log.t), "duration_s": float(log.t[-1] - log.t[0]),
                  "t_start_s": float(log.t[0]), "heading": "log" if log.hd is not None else "tangent",
                  "n_stretches": len(stretches), "n_resampled": int(sum(len(s.t) for s in stretches)),
                  "repeated_stamps_dropped": int(log.extra.get("repeated_stamps_dropped", 0))})
    if odom is not None:
        facts["odom_n_poses"] = len(odom.t)
    return stretches, facts, log


def import_log(source: Path, out: Path, opts: ImportOptions, *,
               on_progress: Callable[[int, int], None] | None = None) -> dict:
    """Import the log ``source`` into the dataset folder ``out`` (or resume that import).

    Parameters
    ----------
    source : Path
        The log: a ROS bag (file, or ROS 2 bag folder), a TUM, KITTI, CSV or .npz file.
    out : Path
        The dataset folder (created; a folder of another dataset is refused).
    opts : ImportOptions
    on_progress : callable, optional
        ``on_progress(done, total)`` in windows, as shards are written.

    Returns
    -------
    dict with ``made`` and ``kept`` shard counts and ``manifest``.

    Raises
    ------
    SourceError, ConfigError, DatasetError
        Bad input (exit 2); nothing is written under a final name.
    """
    source = Path(source)
    stretches, facts, _ = prepare(source, opts)
    T = opts.n_steps
    blocks = blocks_of(stretches, n_steps=T, stride=opts.the_stride, block=opts.the_block)
    if not blocks:
        longest = max((len(s.t) - 1 for s in stretches), default=0)
        raise SourceError(f"{source.name}: too short for one window: its longest stretch without a gap is {longest} "
                          f"step(s) of {opts.dt_s:g} s, a window needs {T} (--steps); lower --steps or raise --gap "
                          f"(now {facts['gap_s']:.4g} s)")
    splits = assign(blocks, opts.train_fraction)
    if 0 < opts.train_fraction < 1 and len(set(splits)) < 2:
        raise SourceError(f"{source.name}: {len(blocks)} block(s) of up to {opts.the_block} steps cannot be split "
                          f"{opts.train_fraction:g}/{1 - opts.train_fraction:g} into train and eval; lower --block "
                          "(the default is 10 windows) or pass --train-fraction 1")
    windows = window_index(stretches, blocks, splits, n_steps=T)
    arena = arena_for(opts, np.concatenate([s.pos for s in stretches]))
    versions = {}
    if opts.kind == "rosbag":
        try:
            versions["rosbags"] = version("rosbags")
        except PackageNotFoundError:
            pass
    block_counts = {"train": splits.count("train"), "eval": splits.count("eval")}
    block = {
        "file": source.name,
        "sha256": source_sha256(source),
        "kind": opts.kind,
        **facts,
        "plane": opts.the_plane,
        "dt_s": opts.dt_s,
        "stride": opts.the_stride,
        "block_steps": opts.the_block,
        "n_blocks": block_counts,
        "min_speed_mps": opts.min_speed_mps,
        "arena": opts.arena,
        "margin_m": opts.margin_m if opts.arena == "bbox" else None,
        "licence": opts.licence,
        "versions": versions,
    }
    paths = [s.pos for s in stretches] + [stretches[b.stretch].pos[b.start : b.stop] for b in blocks]
    kinds = ["path"] * len(stretches) + splits
    return write_dataset(out, opts, windows, arena, block, paths=paths, path_splits=kinds, on_progress=on_progress)
