"""Generate a dataset: plan the shards, make each from its own seed, in parallel processes, resumably.

Writers of one folder are kept apart by the locks of :mod:`trajgen.dataset.lock`: a whole-dataset run holds the
folder lock exclusively, a ``--shard-range`` job holds it shared (so that the jobs of a cluster array run side
by side), and every job holds each shard's own lock while making it and the brief meta lock while checking the
folder, saving the config and writing the manifest.
"""

from __future__ import annotations

import atexit
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from trajgen.backends import Backend, make_backend
from trajgen.config import GenerationConfig
from trajgen.dataset.atomic import remove_stale_temps, write_json
from trajgen.dataset.card import write_card
from trajgen.dataset.folder import check_folder, save_config
from trajgen.dataset.lock import describe_holders, file_lock, folder_lock, is_locked, meta_lock, read_holders
from trajgen.dataset.manifest import current_manifest, finalize
from trajgen.dataset.plan import (
    CONFIG_FILE,
    RECEIPTS,
    ShardSpec,
    make_receipt,
    parse_shard_range,
    plan_shards,
    receipt_path,
    shard_lock_path,
    shard_metadata,
    shard_seed,
    verified_receipt,
)
from trajgen.dataset.shards import write_shard
from trajgen.dataset.workers import run_parallel
from trajgen.errors import ConfigError, DatasetError
from trajgen.recorder import draw_episodes, record

KINEMATIC_BATCH = 4096  # trajectories stepped together by the kinematic backend: cache-sized, bounds memory

_WORKER_BACKEND: dict[str, Backend] = {}  # one physics world per process, reused across its shards


@atexit.register
def _close_backends() -> None:
    # before the interpreter tears its modules down: a pybullet client closed later printed "Exception ignored"
    for backend in _WORKER_BACKEND.values():
        backend.close()
    _WORKER_BACKEND.clear()


def _backend_for(cfg: GenerationConfig, n: int) -> Backend:
    if cfg.env.backend == "kinematic":
        return make_backend(cfg.env, n)
    key = cfg.content_hash()
    if key not in _WORKER_BACKEND:
        for old in _WORKER_BACKEND.values():
            old.close()
        _WORKER_BACKEND.clear()
        _WORKER_BACKEND[key] = make_backend(cfg.env, 1)
    return _WORKER_BACKEND[key]


def make_shard_arrays(
    cfg: GenerationConfig, spec: ShardSpec, progress: Callable[[int], None] | None = None
) -> dict[str, np.ndarray]:
    """The field arrays of one shard, from its own seed. ``progress(k)`` is called as trajectories finish."""
    rng = np.random.default_rng(shard_seed(cfg.seed, spec.global_index))
    draws = draw_episodes(rng, cfg.per_shard, cfg.env)
    parts = []
    if cfg.env.backend == "kinematic":
        for a in range(0, cfg.per_shard, KINEMATIC_BATCH):
            b = min(cfg.per_shard, a + KINEMATIC_BATCH)
            parts.append(record(_backend_for(cfg, b - a), draws[a:b], cfg.env))
            if progress:
                progress(b - a)
    else:
        backend = _backend_for(cfg, 1)
        for j in range(cfg.per_shard):
            parts.append(record(backend, draws[j : j + 1], cfg.env))
            if progress:
                progress(1)
    arrays = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    first = spec.global_index * cfg.per_shard
    return {"traj_id": np.arange(first, first + cfg.per_shard, dtype=np.int64), **arrays}


def generate_shard(
    cfg: GenerationConfig, spec: ShardSpec, out: Path, progress: Callable[[int], None] | None = None
) -> dict[str, Any] | None:
    """Make, write and receipt one shard under its lock; return the receipt, or None if another process holds
    the shard's lock (it is making that shard)."""
    out = Path(out)
    with file_lock(shard_lock_path(out, spec), wait=False) as held:
        if held is False:
            return None
        for path in (out / spec.path, receipt_path(out, spec)):  # only we write this shard now: leftovers are stale
            remove_stale_temps(path)
        arrays = make_shard_arrays(cfg, spec, progress)
        digest, size = write_shard(out / spec.path, arrays, cfg.format, shard_metadata(cfg, spec))
        receipt = make_receipt(cfg, spec, sha256=digest, size=size)
        write_json(receipt_path(out, spec), receipt)
        return receipt


def _shard_task(
    cfg: GenerationConfig, spec: ShardSpec, out: str, progress: Callable[[int], None] | None = None
) -> dict[str, Any] | None:
    return generate_shard(cfg, spec, Path(out), progress=progress)


def _finish(out: Path, cfg: GenerationConfig, verified: dict, name: str | None, ranged: bool, notes: list) -> dict | None:
    """Write the card and manifest if every shard is finished and they are not current already."""
    receipts = []
    for s in plan_shards(cfg):
        r = verified.get(s.path)
        if r is None and not is_locked(shard_lock_path(out, s)):
            r = verified_receipt(cfg, s, out, check_hash=False)
        if r is None:
            return None
        receipts.append(r)
    current = current_manifest(out, cfg, receipts, name)
    if current is not None:
        if not (out / "README.md").is_file():
            write_card(out, current)
        return current
    try:
        return finalize(out, cfg, name=name, verified=verified)
    except DatasetError as exc:
        if not ranged:
            raise
        notes.append(str(exc))  # another job's shard: this job's own work is done
        return None


def generate(
    cfg: GenerationConfig,
    out: Path,
    *,
    workers: int = 1,
    shard_range: str | None = None,
    on_progress: Callable[[int, int], None] | None = None,
    finalize_when_done: bool = True,
    name: str | None = None,
) -> dict:
    """Generate (or resume) the dataset ``cfg`` in ``out``.

    Parameters
    ----------
    workers : int
        Processes (one pybullet client each). Shards are the unit of work.
    shard_range : str, optional
        ``"A:B"``: only global shards A … B−1 (for cluster array jobs, which may run at the same time into one
        folder); the manifest is then written only if every shard of the dataset is finished.
    on_progress : callable, optional
        ``on_progress(done, total)`` in trajectories, called from this process; first called once the folder
        has been checked, before the first shard.

    Returns
    -------
    dict with ``made``, ``kept`` and ``left`` (being made by another process) shard counts, ``manifest`` (the
    manifest dict, or None if incomplete) and ``notes`` (what was found and repaired, for the user).

    Raises
    ------
    LockHeldError
        Another process writes to ``out`` in a conflicting way (a whole-dataset run, or ``trajgen manifest``).
    NoSpaceError, WorkerError, Interrupted
        The run stopped; finished shards are kept and a rerun resumes.
    """
    out = Path(out)
    if workers < 1:
        raise ConfigError(f"--workers: expected a positive integer, got {workers}")
    wanted = parse_shard_range(shard_range, cfg.n_shards)
    if out.exists() and not out.is_dir():
        raise DatasetError(f"--out {out} is a file; expected a folder for the dataset")
    out.mkdir(parents=True, exist_ok=True)
    ranged = shard_range is not None
    with folder_lock(out, shared=ranged):
        with meta_lock(out):
            notes = check_folder(cfg, out)
            for shared in (out / CONFIG_FILE, out / "manifest.json", out / "README.md"):
                remove_stale_temps(shared)  # every writer of these holds the meta lock: leftovers are stale
            save_config(cfg, out)
        specs = [s for s in plan_shards(cfg) if s.global_index in wanted]
        # receipts whose file this call has hashed (the kept ones) or written (the new ones): finalize trusts them
        verified = {s.path: r for s in specs if (r := verified_receipt(cfg, s, out)) is not None}
        todo = [s for s in specs if s.path not in verified]
        total, done, left = len(todo) * cfg.per_shard, 0, []
        if on_progress:
            on_progress(0, total)

        def take(spec: ShardSpec, receipt: dict | None) -> None:
            if receipt is None:
                left.append(spec)
            else:
                verified[spec.path] = receipt

        if workers == 1 or len(todo) <= 1:
            for spec in todo:

                def tick(k: int) -> None:
                    nonlocal done
                    done += k
                    if on_progress:
                        on_progress(done, total)

                take(spec, generate_shard(cfg, spec, out, progress=tick))
        elif todo:
            run_parallel(
                _shard_task,
                [(cfg, s, str(out)) for s in todo],
                workers=workers,
                folders=[out / "train", out / "eval", out / RECEIPTS],
                on_result=lambda task, receipt: take(task[1], receipt),
                on_progress=(lambda d: on_progress(min(d, total), total)) if on_progress else None,
            )
        if on_progress:
            on_progress(total, total)
        if left:
            holders = describe_holders(read_holders(shard_lock_path(out, left[0])))
            notes.append(f"{len(left)} shard(s) were being made by another process ({holders}), e.g. {left[0].path}")
        manifest = None
        if finalize_when_done:
            with meta_lock(out):
                manifest = _finish(out, cfg, verified, name, ranged, notes)
    return {"made": len(todo) - len(left), "kept": len(specs) - len(todo), "left": len(left), "manifest": manifest,
            "notes": notes}  # fmt: skip
