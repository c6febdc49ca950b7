"""The dataset manifest (written last), coverage statistics, and validation of a finished dataset."""

from __future__ import annotations

import datetime as _dt
import platform
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from trajgen.arena import ArenaGeometry
from trajgen.config import GenerationConfig, from_dict
from trajgen.dataset.atomic import write_json
from trajgen.dataset.card import write_card
from trajgen.dataset.checks import MANIFEST, describe_path, manifest_problem
from trajgen.dataset.plan import plan_shards, verified_receipt
from trajgen.dataset.schema import concrete_shape, field_specs, schema_version_for
from trajgen.dataset.shards import read_shard, sha256_of
from trajgen.errors import ConfigError, DatasetError

REQUIRED_KEYS = tuple(MANIFEST)
NEAR_WALL_M = 0.5  # the band along the walls whose share of samples the coverage reports (m)


def package_versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in ("trajgen", "pybullet", "numpy", "pyarrow", "h5py", "gymnasium"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def _summary(counts: np.ndarray, near: int, n: int, *, half_m: float) -> dict:
    mean = counts.mean()
    return {
        "bins": int(counts.shape[0]),
        "reachable_half_width_m": half_m,
        "n_samples": int(n),
        "cv": float(counts.std() / mean) if mean > 0 else float("nan"),
        "min_over_mean": float(counts.min() / mean) if mean > 0 else float("nan"),
        "max_over_mean": float(counts.max() / mean) if mean > 0 else float("nan"),
        "near_wall_m": NEAR_WALL_M,
        "fraction_near_wall": near / n if n else float("nan"),
    }


def _histogram(p: np.ndarray, *, half_m: float, bins: int, arena_half_m: float) -> tuple[np.ndarray, int]:
    counts, _, _ = np.histogram2d(p[:, 0], p[:, 1], bins=bins, range=[[-half_m, half_m]] * 2)
    near = int(np.sum(arena_half_m - np.max(np.abs(p), axis=1) < NEAR_WALL_M))
    return counts, near


def occupancy_coverage(positions: np.ndarray, *, half_m: float, bins: int, arena_half_m: float) -> dict:
    """Uniformity of the occupancy of ``positions`` (…, 2) m over a ``bins × bins`` grid of [−half_m, half_m]².

    Returns the coefficient of variation of the bin counts (``cv`` = std / mean; 0 is perfectly uniform), the
    extreme counts relative to the mean, and the fraction of samples within ``NEAR_WALL_M`` of a wall of the
    arena [−arena_half_m, arena_half_m]².
    """
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    counts, near = _histogram(p, half_m=half_m, bins=bins, arena_half_m=arena_half_m)
    return _summary(counts, near, len(p), half_m=half_m)


def free_bins(geometry: ArenaGeometry, edges_x: np.ndarray, edges_y: np.ndarray) -> np.ndarray:
    """(nx, ny) bool: the bins whose four corners the robot's centre can reach (clearance >= its half-width).

    Bins cut by a wall or an obstacle are left out of the coverage: only part of them can be visited, so their
    lower counts say nothing about the policy.
    """
    gx, gy = np.meshgrid(edges_x, edges_y, indexing="ij")
    ok = geometry.clearance(gx + 1j * gy) >= geometry.clearance_m - 1e-6
    return ok[:-1, :-1] & ok[1:, :-1] & ok[:-1, 1:] & ok[1:, 1:]


def dataset_coverage(out: Path, cfg: GenerationConfig, receipts: list[dict]) -> dict:
    """Coverage of all shards' ``target_pos``, accumulated one shard at a time (bounded memory).

    In the plain square the bins tile the square the robot's centre can reach; in any other arena they tile
    the bounding box of that region, and the statistics are over the free bins only (:func:`free_bins`).
    """
    env = cfg.env
    bins = cfg.coverage_bins
    if env.arena.is_plain_square:
        half = env.arena.half_m - env.robot.half_width_m
        edges_x = edges_y = np.linspace(-half, half, bins + 1)
        free = np.ones((bins, bins), dtype=bool)
        geometry = None
    else:
        geometry = ArenaGeometry.of(env)
        (x0, x1), (y0, y1) = geometry.extent
        hw = env.robot.half_width_m
        edges_x, edges_y = np.linspace(x0 + hw, x1 - hw, bins + 1), np.linspace(y0 + hw, y1 - hw, bins + 1)
        free = free_bins(geometry, edges_x, edges_y)
        half = max(x1 - x0, y1 - y0) / 2 - hw
    counts = np.zeros((bins, bins))
    near = n = 0
    for r in receipts:
        pos = read_shard(out / r["path"], ["target_pos"])["target_pos"].reshape(-1, 2).astype(np.float64)
        if geometry is None:
            c, k = _histogram(pos, half_m=half, bins=bins, arena_half_m=env.arena.half_m)
        else:
            c, _, _ = np.histogram2d(pos[:, 0], pos[:, 1], bins=[edges_x, edges_y])
            k = int(np.sum(geometry.clearance(pos[:, 0] + 1j * pos[:, 1]) < NEAR_WALL_M))
        counts += c
        near += k
        n += len(pos)
    # counts[i, j]: x bin i, y bin j (numpy.histogram2d's convention)
    summary = _summary(counts[free], near, n, half_m=half)
    summary["bins"] = bins
    return {**summary, "free_bins": int(free.sum()), "counts_xy": counts.astype(int).tolist(),
            "free_xy": free.astype(int).tolist()}


def finalize(out: Path, cfg: GenerationConfig, *, name: str | None = None, verified: dict | None = None) -> dict:
    """Verify every shard, then write the dataset card and, last, ``manifest.json``.

    ``verified`` maps shard paths to receipts whose files the caller has just hashed or written; those are not
    hashed a second time. The caller holds the folder's locks (:mod:`trajgen.dataset.lock`): ``generate`` and
    ``trajgen manifest`` do.
    """
    out = Path(out)
    verified = verified or {}
    receipts, missing = [], []
    for spec in plan_shards(cfg):
        r = verified.get(spec.path) or verified_receipt(cfg, spec, out)
        (receipts.append(r) if r else missing.append(spec.path))
    if missing:
        raise DatasetError(
            f"cannot write the manifest: {len(missing)} shard(s) missing or corrupted, e.g. {missing[0]}; "
            "rerun `trajgen generate` with the same options to make them"
        )
    (x0, x1), (y0, y1) = cfg.env.arena.extent
    splits: dict[str, dict[str, int]] = {}
    for r in receipts:
        s = splits.setdefault(r["split"], {"n_shards": 0, "n_trajectories": 0})
        s["n_shards"] += 1
        s["n_trajectories"] += r["n_trajectories"]
    manifest = {
        "schema_version": schema_version_for(cfg.env.arena.is_its_box),
        "dataset_version": cfg.dataset_version,
        "name": name or out.resolve().name,
        "created_utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "versions": package_versions(),
        "config": cfg.to_dict(),
        "config_hash": cfg.content_hash(),
        "dt": cfg.env.dt_s,
        "T": cfg.env.n_steps,
        "seed": cfg.seed,
        "format": cfg.format,
        "backend": cfg.env.backend,
        "arena": {"side_m": max(x1 - x0, y1 - y0), "xmin": x0, "xmax": x1, "ymin": y0, "ymax": y1},
        "geometry": ArenaGeometry.of(cfg.env).to_json(),
        "fields": field_specs(noise=cfg.env.noise.enabled, latency=cfg.env.noise.latency_steps > 0),
        "splits": splits,
        "shards": [{k: v for k, v in r.items() if k != "config_hash"} for r in receipts],
        "coverage": dataset_coverage(out, cfg, receipts),
    }
    write_card(out, manifest)
    write_json(out / "manifest.json", manifest)
    return manifest


def load_manifest(out: Path) -> dict:
    """Read and check ``DIR/manifest.json``: every key readers use, with its type; ``config`` made complete.

    Raises
    ------
    DatasetError
        One line naming the file, the first bad key, what was expected and what was found, and the fix.
    """
    out = Path(out)
    if not out.is_dir():
        raise DatasetError(f"expected a dataset folder, got {out} {describe_path(out)}")
    missing = DatasetError(f"{out} has no manifest.json: not a finished trajgen dataset (rerun `trajgen generate`)")
    if not (out / "manifest.json").exists():
        raise missing
    m, problem = manifest_problem(out)
    if problem:
        raise DatasetError(f"{problem}; rebuild it with `trajgen manifest {out}`")
    if m is None:  # removed since it was checked
        raise missing
    return m


def current_manifest(out: Path, cfg: GenerationConfig, receipts: list[dict], name: str | None) -> dict | None:
    """The manifest in ``out`` if it already describes exactly these shards with this config, else None."""
    try:
        m = load_manifest(out)
    except DatasetError:
        return None
    same = (
        m["config"] == cfg.to_dict()
        and m["dataset_version"] == cfg.dataset_version
        and (name is None or m["name"] == name)
        and [(s["path"], s["sha256"]) for s in m["shards"]] == [(r["path"], r["sha256"]) for r in receipts]
    )
    return m if same else None


def config_of(manifest: dict) -> GenerationConfig:
    try:
        return from_dict(GenerationConfig, manifest["config"])
    except (ConfigError, KeyError) as exc:
        raise DatasetError(f"the manifest's config is not valid: {exc}") from None


def validate(out: Path) -> list[str]:
    """Recompute every checksum and check every shard's schema; return one problem string per bad shard."""
    out = Path(out)
    m = load_manifest(out)
    problems = []
    specs = m["fields"]
    for s in m["shards"]:
        path = out / s["path"]
        if not path.is_file():
            problems.append(f"{s['path']}: missing" if not path.exists() else f"{s['path']}: expected a file, got a folder")
            continue
        if sha256_of(path) != s["sha256"]:
            problems.append(f"{s['path']}: sha256 mismatch (file changed or corrupted)")
            continue
        try:
            arrays = read_shard(path)
        except DatasetError as exc:
            problems.append(f"{s['path']}: unreadable ({exc})")
            continue
        for name, spec in specs.items():
            want = (s["n_trajectories"], *concrete_shape(spec["shape"], m["T"]))
            if name not in arrays:
                problems.append(f"{s['path']}: field {name} missing")
            elif arrays[name].shape != want or arrays[name].dtype != np.dtype(spec["dtype"]):
                problems.append(
                    f"{s['path']}: field {name} expected {spec['dtype']}{list(want)}, "
                    f"got {arrays[name].dtype}{list(arrays[name].shape)}"
                )
        ids = arrays.get("traj_id")
        if ids is not None and len(ids) and (ids[0] != s["traj_id_first"] or ids[-1] != s["traj_id_last"]):
            problems.append(f"{s['path']}: traj_id range differs from the manifest")
        bad = [k for k, a in arrays.items() if a.dtype.kind == "f" and not np.isfinite(a).all()]
        if bad:
            problems.append(f"{s['path']}: non-finite values in {', '.join(bad)}")
    listed = {s["path"] for s in m["shards"]}
    for split in m["splits"]:
        for f in sorted((out / split).glob(f"{split}-*")):
            if f"{split}/{f.name}" not in listed:
                problems.append(f"{split}/{f.name}: not listed in the manifest (a reader globbing the split would read it)")
    return problems
