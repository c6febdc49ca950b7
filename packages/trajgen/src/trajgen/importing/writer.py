"""Write an imported dataset in the format of datasets/FORMAT.md, with trajgen's dataset machinery: atomic
shards and receipts, the folder lock, the manifest last, the card; a rerun of the same command resumes.

Layout: train shards first (global indices 0 … n_train − 1), then eval; each holds at most ``per_shard``
windows (the last of a split may hold fewer); ``traj_id`` counts the windows of the whole dataset in that order.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from trajgen.arena import walls_of
from trajgen.config import ArenaConfig
from trajgen.dataset.atomic import remove_stale_temps, write_json
from trajgen.dataset.checks import RECEIPT, check, check_shard_entry, manifest_problem, read_json
from trajgen.dataset.lock import folder_lock, meta_lock
from trajgen.dataset.manifest import NEAR_WALL_M, _summary, free_bins, package_versions
from trajgen.dataset.plan import FIX, RECEIPTS
from trajgen.dataset.schema import schema_version_for
from trajgen.dataset.shards import sha256_of, shard_name, write_shard
from trajgen.errors import DatasetError
from trajgen.importing.area import generation_config, is_its_box
from trajgen.importing.fields import ABSENT_FIELDS, field_specs, window_fields
from trajgen.importing.options import ImportOptions
from trajgen.importing.windows import WindowIndex

IMPORT_FILE = f"{RECEIPTS}/import.json"  # the import's options and source hash, saved before the first shard
_TOP_LEVEL = {"manifest.json", "README.md", "arena.png", RECEIPTS, "train", "eval"}


@dataclass(frozen=True)
class Shard:
    global_index: int
    split: str
    index: int
    path: str
    first: int  # traj_id of its first window
    n: int


def source_sha256(path: Path) -> str:
    """sha256 of the source file; for a folder (a ROS 2 bag), of its files' names and sha256s in sorted order."""
    path = Path(path)
    if path.is_file():
        return sha256_of(path)
    h = hashlib.sha256()
    for f in sorted(p for p in path.rglob("*") if p.is_file()):
        h.update(f"{f.relative_to(path).as_posix()}\0{sha256_of(f)}\n".encode())
    return h.hexdigest()


def plan(n_train: int, n_eval: int, per_shard: int, fmt: str) -> list[Shard]:
    """The shards of ``n_train`` train and ``n_eval`` eval windows, ``per_shard`` at most in each."""
    out: list[Shard] = []
    first = 0
    for split, n in (("train", n_train), ("eval", n_eval)):
        count = -(-n // per_shard)
        for i in range(count):
            k = min(per_shard, n - i * per_shard)
            out.append(Shard(len(out), split, i, f"{split}/{shard_name(split, i, count, fmt)}", first, k))
            first += k
    return out


def _receipt(shard: Shard, digest: str, size: int, chash: str) -> dict[str, Any]:
    return {"split": shard.split, "index": shard.index, "global_index": shard.global_index, "path": shard.path,
            "n_trajectories": shard.n, "seed": {"entropy": 0, "spawn_key": [shard.global_index]}, "sha256": digest,
            "bytes": size, "traj_id_first": shard.first, "traj_id_last": shard.first + shard.n - 1,
            "config_hash": chash}  # fmt: skip


def _kept_receipt(out: Path, shard: Shard, chash: str) -> dict | None:
    """The receipt of a finished shard of this very import whose file matches it, else None."""
    rp = out / RECEIPTS / (Path(shard.path).name + ".json")
    try:
        r = read_json(rp, "a shard receipt")
        check(r, RECEIPT, "")
        check_shard_entry(r, "")
    except (FileNotFoundError, DatasetError, ValueError):
        return None
    want = _receipt(shard, r["sha256"], r["bytes"], chash)
    f = out / shard.path
    if r != want or not f.is_file() or f.stat().st_size != r["bytes"] or sha256_of(f) != r["sha256"]:
        return None
    return r


def check_folder(out: Path, chash: str, shards: list[Shard]) -> None:
    """Refuse a folder holding anything but (part of) this very import: another manifest, import record or
    receipt, a file that is not one of its shards, or anything that is not a trajgen dataset."""
    if out.exists() and not out.is_dir():
        raise DatasetError(f"--out {out} is a file; expected a folder for the dataset")
    if not out.exists():
        return
    other = f"{out} already holds another dataset"
    manifest, broken = manifest_problem(out)
    if manifest is not None and manifest.get("config_hash") != chash:
        raise DatasetError(f"{other} ({manifest['name']}, made from another source or with other options); {FIX}")
    if broken:
        raise DatasetError(f"{broken}; delete that folder and rerun this command")
    strangers = sorted(p.name for p in out.iterdir() if p.name not in _TOP_LEVEL and not p.name.startswith("."))
    if strangers:
        raise DatasetError(f"{out} is not empty and is not a trajgen dataset (it holds {strangers[0]}); {FIX}")
    for name in (RECEIPTS, "train", "eval"):
        if (out / name).exists() and not (out / name).is_dir():
            raise DatasetError(f"{out / name}: expected a folder, got a file; {FIX}")
    try:
        saved = read_json(out / IMPORT_FILE, "the import record")
    except FileNotFoundError:
        saved = None
    if (out / RECEIPTS / "config.json").exists() or (saved is not None and (not isinstance(saved, dict)
                                                                             or saved.get("config_hash") != chash)):
        raise DatasetError(f"{other} (its {RECEIPTS} folder is of another generation or import); {FIX}")
    names = {Path(s.path).name for s in shards}
    if (out / RECEIPTS).is_dir():
        for rp in (out / RECEIPTS).glob("*.json"):
            if rp.name != "import.json" and rp.name[: -len(".json")] not in names:
                raise DatasetError(f"{other} (shard receipt {rp.name} is not one this import makes); {FIX}")
    planned = {s.path for s in shards}
    for split in ("train", "eval"):
        if (out / split).is_dir():
            for f in sorted((out / split).iterdir()):
                if not f.name.startswith(".") and f"{split}/{f.name}" not in planned:
                    raise DatasetError(f"{other} (shard {split}/{f.name} is not one this import makes); {FIX}")


class Coverage:
    """The manifest's ``coverage`` of the windows' ``target_pos``, accumulated shard by shard, over a
    ``bins × bins`` grid of the arena's bounding box (statistics over the free bins only)."""

    def __init__(self, arena: ArenaConfig, bins: int = 16):
        self.geometry = walls_of(arena)
        (x0, x1), (y0, y1) = self.geometry.extent
        self.edges = np.linspace(x0, x1, bins + 1), np.linspace(y0, y1, bins + 1)
        self.half = max(x1 - x0, y1 - y0) / 2
        self.bins = bins
        self.counts = np.zeros((bins, bins))
        self.near = self.n = 0

    def add(self, positions: np.ndarray) -> None:
        """Count ``positions`` (k, 2) m."""
        p = positions.reshape(-1, 2).astype(np.float64)
        counts, _, _ = np.histogram2d(p[:, 0], p[:, 1], bins=list(self.edges))
        self.counts += counts
        self.near += int(np.sum(self.geometry.clearance(p[:, 0] + 1j * p[:, 1]) < NEAR_WALL_M))
        self.n += len(p)

    def result(self) -> dict:
        free = free_bins(self.geometry, *self.edges)
        summary = _summary(self.counts[free] if free.any() else self.counts.ravel(), self.near, self.n, half_m=self.half)
        summary["bins"] = self.bins
        return {**summary, "free_bins": int(free.sum()), "counts_xy": self.counts.astype(int).tolist(),
                "free_xy": free.astype(int).tolist()}


def write_dataset(out: Path, opts: ImportOptions, windows: WindowIndex, arena: ArenaConfig, source: dict,
                  *, paths: list[np.ndarray], path_splits: list[str] | None = None, on_progress: Callable[[int, int], None] | None = None) -> dict:
    """Write (or resume) the dataset of ``windows`` in ``out``; return ``{"made", "kept", "manifest"}``.

    ``source`` is the manifest's ``source`` block (its ``sha256`` is part of the rerun check); ``paths`` (m, 2) m
    are drawn on the card's picture, coloured by ``path_splits`` (see
    :func:`~trajgen.importing.card.write_import_card`).
    """
    out = Path(out)
    n = len(windows)
    chash = opts.content_hash(source["sha256"])
    per_shard = min(opts.per_shard, max(windows.n_train, n - windows.n_train))
    shards = plan(windows.n_train, n - windows.n_train, per_shard, opts.format)
    n_train_shards = sum(s.split == "train" for s in shards)
    cfg = generation_config(opts, arena, n_shards=len(shards), n_train_shards=n_train_shards, per_shard=per_shard)
    check_folder(out, chash, shards)
    out.mkdir(parents=True, exist_ok=True)
    version = schema_version_for(is_its_box(arena))
    made = kept = 0
    with folder_lock(out):
        with meta_lock(out):
            check_folder(out, chash, shards)  # again, now that no other writer can change it
            for shared in (out / IMPORT_FILE, out / "manifest.json", out / "README.md", out / "arena.png"):
                remove_stale_temps(shared)
            record = {"config_hash": chash, "options": opts.to_dict(), "source_sha256": source["sha256"]}
            try:
                unchanged = read_json(out / IMPORT_FILE, "the import record") == record
            except FileNotFoundError:
                unchanged = False
            if not unchanged:
                write_json(out / IMPORT_FILE, record)
        receipts = []
        cover = Coverage(arena)
        if on_progress:
            on_progress(0, n)
        for s in shards:
            pos, hd, opos, ohd = windows.poses(s.first, s.first + s.n)
            cover.add(pos[:, 1:])
            r = _kept_receipt(out, s, chash)
            if r is None:
                for p in (out / s.path, out / RECEIPTS / (Path(s.path).name + ".json")):
                    remove_stale_temps(p)
                arrays = window_fields(pos, hd, opts.dt_s, first_id=s.first, odom_pos=opos, odom_hd=ohd)
                meta: dict[str, str | int] = {"schema_version": version, "split": s.split, "shard_index": s.global_index,
                                              "seed": "import"}
                digest, size = write_shard(out / s.path, arrays, opts.format, meta)
                r = _receipt(s, digest, size, chash)
                write_json(out / RECEIPTS / (Path(s.path).name + ".json"), r)
                made += 1
            else:
                kept += 1
            receipts.append(r)
            if on_progress:
                on_progress(s.first + s.n, n)
        splits: dict[str, dict[str, int]] = {}
        for r in receipts:
            sp = splits.setdefault(r["split"], {"n_shards": 0, "n_trajectories": 0})
            sp["n_shards"] += 1
            sp["n_trajectories"] += r["n_trajectories"]
        entries = [{k: v for k, v in r.items() if k != "config_hash"} for r in receipts]
        with meta_lock(out):
            current, _ = manifest_problem(out)
            if current is not None and current["config_hash"] == chash and current["shards"] == entries:
                if not (out / "README.md").is_file() or not (out / "arena.png").is_file():
                    from trajgen.importing.card import write_import_card

                    write_import_card(out, current, arena, paths, path_splits)
                return {"made": made, "kept": kept, "manifest": current}
            (x0, x1), (y0, y1) = arena.extent
            manifest = {
                "schema_version": version,
                "dataset_version": cfg.dataset_version,
                "name": opts.name or out.resolve().name,
                "created_utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
                "versions": {**package_versions(), **source.get("versions", {})},
                "config": cfg.to_dict(),
                "config_hash": chash,
                "dt": opts.dt_s,
                "T": opts.n_steps,
                "seed": 0,
                "format": opts.format,
                "backend": "import",
                "arena": {"side_m": max(x1 - x0, y1 - y0), "xmin": x0, "xmax": x1, "ymin": y0, "ymax": y1},
                "geometry": walls_of(arena).to_json(),
                "fields": field_specs(odom=windows.has_odometry),
                "absent_fields": list(ABSENT_FIELDS),
                "splits": splits,
                "shards": entries,
                "coverage": cover.result(),
                "source": {k: v for k, v in source.items() if k != "versions"},
            }
            from trajgen.importing.card import write_import_card

            write_import_card(out, manifest, arena, paths, path_splits)
            write_json(out / "manifest.json", manifest)
    return {"made": made, "kept": kept, "manifest": manifest}
