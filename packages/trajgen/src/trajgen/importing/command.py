"""The ``trajgen import`` command: its options, its help, and its lines in ``trajgen info``.

Built by :func:`make_import_command` from the CLI's arena-file reader, so that this module imports nothing of
:mod:`trajgen.cli` (and nothing heavy before the command runs).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Annotated

import typer

from trajgen.progress import progress_bar, stderr_console

IMPORT_HELP = """Import a recorded path (a ROS bag, or a TUM, KITTI, CSV or .npz pose log) as a dataset of windows in the format of datasets/FORMAT.md, so that slgcm and gridstats run on it unchanged.

\b Steps: read the poses (time from the header stamps of bags, from the first column of text logs); split the log where stamps are more than --gap apart; resample every --dt seconds (linear in position, shortest arc in heading); cut windows of --steps steps every --stride steps inside blocks of --block steps; put whole blocks in train or eval (70/30 by windows, interleaved along the path), so that train and eval never share a stretch of path; compute lin_vel, ang_vel, ego_vel (and odom_* from --odom-topic) by the identities of FORMAT.md. action and cmd_ang (simulator commands) are absent and listed in the manifest's absent_fields.

\b
Kinds:
  rosbag  ROS 1 .bag, ROS 2 bag folder (.db3 or .mcap) via rosbags (pip install 'trajgen\\[ros]'): nav_msgs/msg/Odometry, geometry_msgs/msg/PoseStamped, geometry_msgs/msg/PoseWithCovarianceStamped, tf2_msgs/msg/TFMessage (with --tf)
  tum     lines 't x y z qx qy qz qw' (# comments)
  kitti   lines of the 3x4 pose [R|t], row by row, with --times FILE (one stamp per line)
  csv     a header row; --columns names the t, x, y (and yaw) columns
  npz     arrays t (n,), pos (n, 2) and optionally hd or yaw (n,)

\b Planes: xy (z up; heading = yaw of the body x axis) is the default; xz (the camera frame: x right, y down, z forward; KITTI's default) takes positions (x, z) and the heading of the body z axis, counter-clockwise seen from above. Without a heading in the log, the path tangent gives one (held below --min-speed).

\b Positions are written as recorded (metres, the log's world frame); --arena only describes the area: bbox (the path's bounding box plus --margin), S (a square of side S m) or WxH (a rectangle), both centred on the origin, or --arena-file. A position outside the arena is an error.

\b
Rerunning the same command resumes (verified shards are kept); another command into the same folder is
refused. Example:
  trajgen import run.bag --kind rosbag --topic /ground_truth --odom-topic /odom --out data/run --dt 0.2"""

IMPORT_EPILOG_INVALID = (
    "an unreadable or malformed log, a missing topic or column, an unsupported message type, stamps going "
    "backwards, a log too short for one window, an --out that holds something else"
)


def make_import_command(*, read_arena_file: Callable[[Path], dict]) -> Callable[..., None]:
    """The typer command function of ``trajgen import``, reading ``--arena-file`` with the CLI's
    ``read_arena_file``."""

    def import_command(
        source: Annotated[Path, typer.Argument(help="The log: a .bag file or ROS 2 bag folder, a TUM, KITTI, CSV or .npz file.")],
        out: Annotated[Path, typer.Option("--out", "-o", help="Dataset folder to create (or resume).")],
        kind: Annotated[str, typer.Option(help="rosbag, tum, kitti, csv or npz.")],
        dt: Annotated[float | None, typer.Option(help="Resampling period = the dataset's dt, seconds (default: 0.2, "
                                                      "trajgen generate's).")] = None,
        steps: Annotated[int, typer.Option(help="Steps per window T.")] = 100,
        stride: Annotated[int | None, typer.Option(help="Steps between window starts (default: --steps).")] = None,
        block: Annotated[int | None, typer.Option(help="Steps per block of path assigned whole to train or eval "
                                                       "(default: 10 x --steps).")] = None,
        plane: Annotated[str | None, typer.Option(help="Ground plane: xy or xz (default: xz for kitti, else xy).")] = None,
        gap: Annotated[float | None, typer.Option(help="Split the log where stamps are more than this apart, seconds "
                                                       "(default: the larger of 2 x dt and 5 x the median interval).")] = None,
        min_speed: Annotated[float, typer.Option(help="Heading from the tangent: hold the last one below this speed, m/s.")] = 0.05,
        topic: Annotated[str | None, typer.Option(help="rosbag: the pose source (the ground truth when there is "
                                                       "odometry too): Odometry, PoseStamped, PoseWithCovarianceStamped or a TFMessage topic with --tf.")] = None,
        odom_topic: Annotated[str | None, typer.Option(help="rosbag: the odometry source (nav_msgs/msg/Odometry or "
                                                            "a pose topic) of the odom_* fields.")] = None,
        tf: Annotated[str | None, typer.Option(help="rosbag: PARENT:CHILD, the transform of a TFMessage topic "
                                                    "(--topic, default /tf), e.g. map:base_link.")] = None,
        times: Annotated[Path | None, typer.Option(help="kitti: the times file, one stamp in seconds per pose row.")] = None,
        columns: Annotated[str, typer.Option(help="csv: the names of the t, x, y (and optional yaw) columns.")] = "t,x,y,yaw",
        arena: Annotated[str, typer.Option(help="bbox, a square's side S, or WxH (metres, centred on the origin).")] = "bbox",
        margin: Annotated[float, typer.Option(help="--arena bbox: margin around the path, metres.")] = 0.5,
        arena_file: Annotated[Path | None, typer.Option(help="YAML or JSON arena file, as for trajgen generate "
                                                             "(overrides --arena).")] = None,
        train_fraction: Annotated[float, typer.Option(help="Share of the windows in train (whole blocks).")] = 0.7,
        per_shard: Annotated[int, typer.Option(help="Windows per shard, at most.")] = 1000,
        format: Annotated[str, typer.Option(help="Shard format: parquet or hdf5 (or h5).")] = "parquet",
        name: Annotated[str | None, typer.Option(help="Dataset name (default: the folder name).")] = None,
        licence: Annotated[str, typer.Option(help="Licence of the source data (the card's license), e.g. cc-by-4.0.")] = "unknown",
        quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
    ) -> None:
        from trajgen.config import EnvConfig
        from trajgen.importing import ImportOptions, import_log

        opts = ImportOptions(
            kind=kind, dt_s=EnvConfig().dt_s if dt is None else dt, n_steps=steps, stride=stride or 0,
            block_steps=block or 0, plane=plane or "", gap_s=gap or 0.0, min_speed_mps=min_speed, topic=topic or "",
            odom_topic=odom_topic or "", tf=tf or "", columns=tuple(c.strip() for c in columns.split(",")),
            times_file=str(times) if times is not None else "",
            arena="file" if arena_file is not None else arena,
            arena_config=read_arena_file(arena_file) if arena_file is not None else {},
            margin_m=margin, train_fraction=train_fraction, per_shard=per_shard,
            format="hdf5" if format == "h5" else format, name=name or "", licence=licence)
        t0 = time.perf_counter()
        with progress_bar(f"import → {out}", quiet=quiet) as on_progress:
            result = import_log(source, out, opts, on_progress=on_progress)
        m = result["manifest"]
        src = m["source"]
        n = sum(s["n_trajectories"] for s in m["splits"].values())
        stderr_console().print(
            f"imported {src['n_poses']} poses ({src['duration_s']:.1f} s, {src['n_stretches']} stretch(es)) as {n} "
            f"windows of {m['T']} x {m['dt']} s: made {result['made']} shard(s), kept {result['kept']}, in "
            f"{time.perf_counter() - t0:.1f} s", highlight=False, soft_wrap=True)
        print(out / "manifest.json")

    return import_command


def info_lines(dataset: Path, m: dict, size: int) -> list[str]:
    """The lines of ``trajgen info`` for an imported dataset."""
    from trajgen.dataset.card import arena_text

    src, cov = m["source"], m["coverage"]
    picked = ", ".join(f"{k} {src[k]}" for k in ("topic", "odom_topic", "tf", "columns", "times_file") if src.get(k))
    lines = [
        f"dataset      {m['name']}  (version {m['dataset_version']}, schema {m['schema_version']}, created {m['created_utc']})",
        f"location     {dataset.resolve()}",
        f"backend      import from {src['kind']} {src['file']} (sha256 {src['sha256'][:16]}...)" + (f"; {picked}" if picked else ""),
        f"source       {src['n_poses']} poses over {src['duration_s']:.1f} s, plane {src['plane']}, split at gaps > "
        f"{src['gap_s']:.4g} s into {src['n_stretches']} stretch(es); licence {src['licence']}",
        f"windows      T = {m['T']} steps of dt = {m['dt']} s every {src['stride']} steps, in blocks of {src['block_steps']} "
        f"steps ({src['n_blocks']['train']} train, {src['n_blocks']['eval']} eval)",
        f"arena        {arena_text(m)}, x in [{m['arena']['xmin']:g}, {m['arena']['xmax']:g}] m, "
        f"y in [{m['arena']['ymin']:g}, {m['arena']['ymax']:g}] m",
    ]
    for split, s in m["splits"].items():
        lines.append(f"split        {split:<5} {s['n_shards']:>4} shards {s['n_trajectories']:>9} windows")
    lines += [
        f"size         {size / 1e6:.2f} MB in {len(m['shards'])} shards, format {m['format']}",
        f"coverage     CV {cov['cv']:.3f} over the {cov.get('free_bins', cov['bins'] ** 2)} free bins of a "
        f"{cov['bins']}x{cov['bins']} grid; {100 * cov['fraction_near_wall']:.1f}% within {cov['near_wall_m']} m of a wall",
        f"fields       {', '.join(m['fields'])}",
        f"absent       {', '.join(m.get('absent_fields', []))}",
        "versions     " + ", ".join(f"{k} {v}" for k, v in m["versions"].items()),
    ]
    return lines
