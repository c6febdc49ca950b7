"""Generate a dataset: plan the shards, make each from its own seed, in parallel processes, resumably."""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import queue
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from trajgen.config import GenerationConfig, from_dict
from trajgen.dataset.schema import SCHEMA_VERSION
from trajgen.dataset.shards import sha256_of, shard_name, write_shard
from trajgen.errors import ConfigError, DatasetError
from trajgen.recorder import draw_episodes, make_backend, record

RECEIPTS = "_shards"
KINEMATIC_BATCH = 4096  # trajectories stepped together by the kinematic backend: cache-sized, bounds memory


@dataclass(frozen=True)
class ShardSpec:
    """Where one shard goes and which seed makes it."""

    global_index: int
    split: str
    index: int
    count: int
    path: str  # relative to the dataset folder

    @property
    def name(self) -> str:
        return Path(self.path).name


def plan_shards(cfg: GenerationConfig) -> list[ShardSpec]:
    """All shards of ``cfg``: the first ``n_train_shards`` global indices are ``train``, the rest ``eval``."""
    n_train = cfg.n_train_shards
    counts = {"train": n_train, "eval": cfg.n_shards - n_train}
    specs = []
    for g in range(cfg.n_shards):
        split, index = ("train", g) if g < n_train else ("eval", g - n_train)
        name = shard_name(split, index, counts[split], cfg.format)
        specs.append(ShardSpec(g, split, index, counts[split], f"{split}/{name}"))
    return specs


def shard_seed(seed: int, global_index: int) -> np.random.SeedSequence:
    """The seed sequence of shard ``global_index``; independent of the number of shards and the split."""
    return np.random.SeedSequence(entropy=seed, spawn_key=(global_index,))


_WORKER_BACKEND: dict = {}  # one physics world per process, reused across its shards


def _backend_for(cfg: GenerationConfig, n: int):
    if cfg.env.backend == "kinematic":
        return make_backend(cfg.env, n)
    key = cfg.content_hash()
    if key not in _WORKER_BACKEND:
        for old in _WORKER_BACKEND.values():
            old.close()
        _WORKER_BACKEND.clear()
        _WORKER_BACKEND[key] = make_backend(cfg.env, 1)
    return _WORKER_BACKEND[key]


def make_shard_arrays(cfg: GenerationConfig, spec: ShardSpec, progress: Callable[[int], None] | None = None):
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


def _write_json_atomic(path: Path, obj) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(obj, indent=2, sort_keys=False) + "\n")
    os.replace(tmp, path)


def receipt_path(out: Path, spec: ShardSpec) -> Path:
    return out / RECEIPTS / (spec.name + ".json")


def generate_shard(cfg: GenerationConfig, spec: ShardSpec, out: Path, progress=None) -> dict:
    """Make, write and receipt one shard; return the receipt."""
    arrays = make_shard_arrays(cfg, spec, progress)
    seed = shard_seed(cfg.seed, spec.global_index)
    meta = {
        "schema_version": SCHEMA_VERSION,
        "split": spec.split,
        "shard_index": spec.global_index,
        "seed": f"{cfg.seed}/{spec.global_index}",
    }
    digest, size = write_shard(out / spec.path, arrays, cfg.format, meta)
    receipt = {
        "split": spec.split,
        "index": spec.index,
        "global_index": spec.global_index,
        "path": spec.path,
        "n_trajectories": cfg.per_shard,
        "seed": {"entropy": seed.entropy, "spawn_key": list(seed.spawn_key)},
        "sha256": digest,
        "bytes": size,
        "traj_id_first": int(arrays["traj_id"][0]),
        "traj_id_last": int(arrays["traj_id"][-1]),
        "config_hash": cfg.content_hash(),
    }
    _write_json_atomic(receipt_path(out, spec), receipt)
    return receipt


def verified_receipt(cfg: GenerationConfig, spec: ShardSpec, out: Path, *, check_hash: bool = True) -> dict | None:
    """The receipt of a finished shard whose file matches it, or None if the shard must be (re)made."""
    rp = receipt_path(out, spec)
    if not rp.exists() or not (out / spec.path).exists():
        return None
    try:
        receipt = json.loads(rp.read_text())
    except json.JSONDecodeError:
        return None
    if receipt.get("config_hash") != cfg.content_hash():
        raise DatasetError(
            f"{out} holds shards of another dataset (config hash differs in {rp.name}); "
            "choose another --out or delete that folder"
        )
    if check_hash and sha256_of(out / spec.path) != receipt.get("sha256"):
        return None
    return receipt


CONFIG_FILE = f"{RECEIPTS}/config.json"  # the generation config, saved before the first shard
_TOP_LEVEL = {"manifest.json", "README.md", RECEIPTS, "train", "eval"}


def _read_json(path: Path, what: str):
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise DatasetError(f"{path} ({what}) is corrupted; delete the dataset folder and generate it again") from None


def check_folder(cfg: GenerationConfig, out: Path) -> None:
    """Refuse an output folder that holds anything but (part of) this very dataset.

    Checked: the manifest's and the saved config's hashes, every shard receipt's hash, and that the split
    folders hold only shard files this config plans (hidden temporary files of killed writers are ignored).
    """
    if out.exists() and not out.is_dir():
        raise DatasetError(f"--out {out} is a file; expected a folder for the dataset")
    if not out.exists():
        return
    want = cfg.content_hash()
    other = f"{out} already holds another dataset"
    fix = "choose another --out or delete that folder"
    if (out / "manifest.json").exists():
        old = _read_json(out / "manifest.json", "the manifest")
        if old.get("config_hash") != want:
            raise DatasetError(f"{other} ({old.get('name', '?')}, made with a different config); {fix}")
    if (out / CONFIG_FILE).exists():
        saved = _read_json(out / CONFIG_FILE, "the saved generation config")
        try:
            same = from_dict(GenerationConfig, saved).content_hash() == want
        except ConfigError:
            same = False
        if not same:
            raise DatasetError(f"{other} (its {CONFIG_FILE} differs from these options); {fix}")
    strangers = sorted(p.name for p in out.iterdir() if p.name not in _TOP_LEVEL and not p.name.startswith("."))
    if strangers:
        raise DatasetError(f"{out} is not empty and is not a trajgen dataset (it holds {strangers[0]}); {fix}")
    if (out / RECEIPTS).is_dir():
        for receipt in sorted((out / RECEIPTS).glob("*.json")):
            if receipt.name != "config.json" and _read_json(receipt, "a shard receipt").get("config_hash") != want:
                raise DatasetError(f"{other} (shard receipt {receipt.name} has a different config); {fix}")
    planned = {spec.path for spec in plan_shards(cfg)}
    for split in ("train", "eval"):
        if (out / split).is_dir():
            for f in sorted((out / split).iterdir()):
                if not f.name.startswith(".") and f"{split}/{f.name}" not in planned:
                    raise DatasetError(f"{other} (shard {split}/{f.name} is not one this config makes); {fix}")


def save_config(cfg: GenerationConfig, out: Path) -> None:
    """Write ``_shards/config.json`` (what ``trajgen manifest`` reads after cluster jobs)."""
    _write_json_atomic(out / CONFIG_FILE, cfg.to_dict())


def load_config(out: Path) -> GenerationConfig:
    path = Path(out) / CONFIG_FILE
    if not path.exists():
        raise DatasetError(f"{out} has no {CONFIG_FILE}: run `trajgen generate --out {out}` first")
    try:
        return from_dict(GenerationConfig, _read_json(path, "the saved generation config"))
    except ConfigError as exc:
        raise DatasetError(f"{path} is not a valid generation config ({exc})") from None


def parse_shard_range(text: str | None, n_shards: int) -> range:
    """``"A:B"`` → range(A, B) of global shard indices (B exclusive); None → all shards."""
    if text is None:
        return range(n_shards)
    try:
        a, b = (int(x) if x else None for x in text.split(":"))
    except ValueError:
        raise DatasetError(f"--shard-range: expected A:B with integers, got {text!r}") from None
    a = 0 if a is None else a
    b = n_shards if b is None else b
    if not 0 <= a < b <= n_shards:
        raise DatasetError(f"--shard-range: expected 0 <= A < B <= {n_shards}, got {text!r}")
    return range(a, b)


def _drain(q) -> int:
    total = 0
    while True:
        try:
            total += q.get_nowait()
        except queue.Empty:
            return total


def _worker(cfg: GenerationConfig, spec: ShardSpec, out: str, q) -> dict:
    return generate_shard(cfg, spec, Path(out), progress=(lambda k: q.put(k)) if q is not None else None)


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
        ``"A:B"``: only global shards A … B−1 (for cluster array jobs); the manifest is then written only if every
        shard of the dataset is finished.
    on_progress : callable, optional
        ``on_progress(done, total)`` in trajectories, called from this process.

    Returns
    -------
    dict with ``made`` and ``kept`` shard counts, and ``manifest`` (the manifest dict, or None if incomplete).
    """
    out = Path(out)
    if workers < 1:
        raise DatasetError(f"--workers: expected a positive integer, got {workers}")
    check_folder(cfg, out)
    wanted = parse_shard_range(shard_range, cfg.n_shards)
    specs = [s for s in plan_shards(cfg) if s.global_index in wanted]
    # receipts whose file this call has hashed (the kept ones) or written (the new ones): finalize trusts them
    verified = {s.path: r for s in specs if (r := verified_receipt(cfg, s, out)) is not None}
    todo = [s for s in specs if s.path not in verified]
    total = len(todo) * cfg.per_shard
    done = 0
    if on_progress:
        on_progress(0, total)
    out.mkdir(parents=True, exist_ok=True)
    save_config(cfg, out)
    if workers == 1 or len(todo) <= 1:
        for spec in todo:

            def tick(k):
                nonlocal done
                done += k
                if on_progress:
                    on_progress(done, total)

            verified[spec.path] = generate_shard(cfg, spec, out, progress=tick)
    elif todo:
        ctx = mp.get_context("spawn")  # fresh interpreters: pybullet clients must not be forked
        with ctx.Manager() as manager, ProcessPoolExecutor(min(workers, len(todo)), mp_context=ctx) as pool:
            q = manager.Queue()
            pending = {pool.submit(_worker, cfg, spec, str(out), q) for spec in todo}
            while pending:
                finished, pending = wait(pending, timeout=0.25, return_when=FIRST_COMPLETED)
                for f in finished:
                    if f.exception() is not None:  # stop the queued shards, then report this one's error
                        for p in pending:
                            p.cancel()
                        raise f.exception()
                    verified[f.result()["path"]] = f.result()
                done += _drain(q)  # manager-queue puts are synchronous, so a finished shard's ticks are all in
                if on_progress:
                    on_progress(done, total)
    if on_progress:
        on_progress(total, total)
    manifest = None
    if finalize_when_done:
        from trajgen.dataset.manifest import finalize

        others = [s for s in plan_shards(cfg) if s.path not in verified]
        if all(verified_receipt(cfg, s, out, check_hash=False) for s in others):
            manifest = finalize(out, cfg, name=name, verified=verified)
    return {"made": len(todo), "kept": len(specs) - len(todo), "manifest": manifest}
