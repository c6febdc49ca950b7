"""The card of an imported dataset: ``DIR/README.md`` (Hugging Face style) and ``DIR/arena.png``, the arena from
above with the resampled path."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from trajgen.config import ArenaConfig
from trajgen.dataset.atomic import write_bytes, write_text
from trajgen.dataset.card import arena_text


def import_card_text(m: dict) -> str:
    """The Markdown of the card of the imported dataset ``m`` (its manifest)."""
    src = m["source"]
    ext = "parquet" if m["format"] == "parquet" else "h5"
    n_total = sum(s["n_trajectories"] for s in m["splits"].values())
    size = "n<1K" if n_total < 1e3 else "1K<n<10K" if n_total < 1e4 else "10K<n<100K" if n_total < 1e5 else "100K<n<1M"
    front = ["---", f"license: {src['licence']}", "pretty_name: " + m["name"],
             "tags: [robotics, trajectories, path-integration, grid-cells, real-data]",
             f"size_categories: [{size}]", "configs:", "- config_name: default", "  data_files:"]
    for split in ("train", "eval"):
        if split in m["splits"]:
            front += [f"  - split: {split}", f"    path: {split}/{split}-*.{ext}"]
    front.append("---")
    rows = "\n".join(f"| `{k}` | {v['dtype']} | {v['shape']} |" for k, v in m["fields"].items())
    splits = "\n".join(f"| {k} | {v['n_shards']} | {v['n_trajectories']} |" for k, v in m["splits"].items())
    what = {"rosbag": "ROS bag", "tum": "TUM trajectory", "kitti": "KITTI pose file", "csv": "CSV log",
            "npz": "NumPy .npz log"}[src["kind"]]
    picked = []
    if src.get("topic"):
        picked.append(f"pose topic `{src['topic']}`" + (f" ({src['topic_type']})" if src.get("topic_type") else ""))
    if src.get("tf"):
        picked.append(f"transform `{src['tf']}`")
    if src.get("odom_topic"):
        picked.append(f"odometry topic `{src['odom_topic']}` (the `odom_*` fields)")
    if src.get("columns"):
        picked.append("columns " + ", ".join(f"`{c}`" for c in src["columns"]))
    if src.get("times_file"):
        picked.append(f"times file `{src['times_file']}`")
    heading = "the log's orientation" if src["heading"] == "log" else (
        f"the path's tangent (held below {src['min_speed_mps']} m/s)")
    cov = m["coverage"]
    body = f"""
# {m['name']}

Windows of a recorded path, imported from the {what} **`{src['file']}`** (sha256 `{src['sha256']}`) by
`trajgen import` {m['versions'].get('trajgen')}: {'; '.join(picked) or 'all poses'}. Licence of the source:
**{src['licence']}**. Schema version {m['schema_version']}; every field, unit and convention is in
`datasets/FORMAT.md` of the trajgen repository.

![The arena from above with the resampled path (grey), its train blocks (blue) and eval blocks (red)](arena.png)

The arena is {arena_text(m)}: x in [{m['arena']['xmin']:g}, {m['arena']['xmax']:g}] m, y in
[{m['arena']['ymin']:g}, {m['arena']['ymax']:g}] m (`geometry` in `manifest.json`). Positions are as recorded, in
metres in the log's world frame, on its {src['plane']} plane; headings come from {heading}.

## Dataset structure

{n_total} windows of T = {m['T']} steps of dt = {m['dt']} s.

| split | shards | windows |
|---|---|---|
{splits}

| field | dtype | shape |
|---|---|---|
{rows}

Absent: {', '.join(f'`{f}`' for f in m['absent_fields'])} (a log has no steering commands).

## Import procedure

- {src['n_poses']} poses over {src['duration_s']:.3f} s, resampled every {m['dt']} s (linear in position, shortest
  arc in heading); the log was split where stamps were more than {src['gap_s']:.4g} s apart, into
  {src['n_stretches']} stretch(es) of {src['n_resampled']} resampled poses.
- Windows of {m['T']} steps start every {src['stride']} steps inside blocks of {src['block_steps']} steps; whole
  blocks go to train or eval ({src['n_blocks']['train']} train, {src['n_blocks']['eval']} eval), so the two never
  share a stretch of path.
- `lin_vel`, `ang_vel` and `ego_vel` follow from consecutive poses by the identities of FORMAT.md.

## Coverage

{cov['n_samples']} positions over the {cov['free_bins']} free bins of a {cov['bins']}×{cov['bins']} grid of the
arena's bounding box: coefficient of variation {cov['cv']:.3f}; {100 * cov['fraction_near_wall']:.1f} % within
{cov['near_wall_m']} m of a wall.

## Provenance

The import's options and the source block are in `manifest.json`; per-shard sha256 checksums are in `shards`.
Check them with `trajgen validate DIR`; the same command on the same file rebuilds the same shards.
"""
    return "\n".join(front) + "\n" + body


def path_image(arena: ArenaConfig, paths: list[np.ndarray], colours: list[tuple[int, int, int]],
               *, size: int = 480) -> np.ndarray:
    """The arena from above with ``paths`` (each (m, 2) m) in ``colours``: (size, size, 3) uint8.

    Each path is filled in with points at most half a pixel apart (vectorised) and painted at once, so that a
    path of a million poses draws as fast as a short one, and as exactly.
    """
    from trajgen.plots import Canvas

    canvas = Canvas(arena, size)
    px = 0.5 / canvas.scale  # half a pixel (m)
    for p, colour in zip(paths, colours, strict=True):
        z = np.asarray(p[:, 0] + 1j * p[:, 1])
        if len(z) > 1:
            k = np.maximum(1, np.ceil(np.abs(np.diff(z)) / px).astype(np.int64))
            seg = np.repeat(np.arange(len(z) - 1), k)
            frac = (np.arange(k.sum()) - np.repeat(np.cumsum(k) - k, k)) / np.repeat(k, k)
            z = np.concatenate([z[seg] + (z[seg + 1] - z[seg]) * frac, z[-1:]])
        canvas.dots(z, colour)
    return canvas.img


#: The picture's colours: the resampled path, then the train and the eval blocks over it.
PATH_GREY, TRAIN_BLUE, EVAL_RED = (170, 170, 170), (31, 119, 180), (214, 39, 40)


def write_import_card(out: Path, manifest: dict, arena: ArenaConfig, paths: list[np.ndarray],
                      splits: list[str] | None = None) -> Path:
    """Write ``out/README.md`` and ``out/arena.png``; return the card's path.

    The picture shows the arena with ``paths``, each (m, 2) m, in grey where ``splits[i]`` is ``"path"``, blue for
    ``"train"`` and red for ``"eval"`` (all blue without ``splits``).
    """
    from trajgen.plots import png_bytes

    colour = {"path": PATH_GREY, "train": TRAIN_BLUE, "eval": EVAL_RED}
    card = Path(out) / "README.md"
    write_text(card, import_card_text(manifest))
    colours = [colour[s] for s in splits] if splits is not None else [TRAIN_BLUE] * len(paths)
    write_bytes(Path(out) / "arena.png", png_bytes(path_image(arena, paths, colours)))
    return card


def rewrite_import_card(out: Path, manifest: dict, *, max_windows: int = 2000) -> Path:
    """``trajgen card`` for an imported dataset: the card again, its picture from the shards' windows (the first
    ``max_windows``; the import itself draws the whole resampled path)."""
    from trajgen.config import from_dict
    from trajgen.dataset.shards import read_shard

    arena = from_dict(ArenaConfig, manifest["config"]["env"]["arena"], path="arena")
    paths: list[np.ndarray] = []
    for s in manifest["shards"]:
        if len(paths) >= max_windows:
            break
        a = read_shard(Path(out) / s["path"], ["init_pos", "target_pos"])
        paths += [np.concatenate([a["init_pos"][i][None], a["target_pos"][i]]) for i in range(len(a["init_pos"]))]
    splits = [s["split"] for s in manifest["shards"] for _ in range(s["n_trajectories"])]
    return write_import_card(out, manifest, arena, paths[:max_windows], splits[: len(paths[:max_windows])])
