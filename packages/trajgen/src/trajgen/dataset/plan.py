"""Which shards a dataset has, where each goes, which seed makes it, and its receipt.

A receipt (``DIR/_shards/NAME.json``) is written after its shard, with the shard's checksum and the config hash;
a shard counts as finished only when its receipt is well-formed, belongs to this config and matches the file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from trajgen.config import GenerationConfig
from trajgen.dataset.checks import RECEIPT, check, check_shard_entry, read_json
from trajgen.dataset.schema import schema_version_for
from trajgen.dataset.shards import sha256_of, shard_name
from trajgen.errors import ConfigError, DatasetError

RECEIPTS = "_shards"  # the folder of the per-shard receipts and the saved config
CONFIG_FILE = f"{RECEIPTS}/config.json"  # the generation config, saved before the first shard
#: The fix named when a folder holds another dataset.
FIX = "choose another --out or delete that folder"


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


def parse_shard_range(text: str | None, n_shards: int) -> range:
    """``"A:B"`` → range(A, B) of global shard indices (B exclusive); None → all shards."""
    if text is None:
        return range(n_shards)
    try:
        a, b = (int(x) if x else None for x in text.split(":"))
    except ValueError:
        raise ConfigError(f"--shard-range: expected A:B with integers, got {text!r}") from None
    a = 0 if a is None else a
    b = n_shards if b is None else b
    if not 0 <= a < b <= n_shards:
        raise ConfigError(f"--shard-range: expected 0 <= A < B <= {n_shards}, got {text!r}")
    return range(a, b)


def receipt_path(out: Path, spec: ShardSpec) -> Path:
    """``DIR/_shards/NAME.json``: written after the shard, with its checksum."""
    return Path(out) / RECEIPTS / (spec.name + ".json")


def shard_lock_path(out: Path, spec: ShardSpec) -> Path:
    """``DIR/_shards/.NAME.lock``: held while the shard is made (see :mod:`trajgen.dataset.lock`)."""
    return Path(out) / RECEIPTS / f".{spec.name}.lock"


def shard_metadata(cfg: GenerationConfig, spec: ShardSpec) -> dict[str, str | int]:
    """The key-value metadata stored in the shard file itself (Parquet schema metadata, HDF5 attributes)."""
    return {
        "schema_version": schema_version_for(cfg.env.arena.is_its_box),
        "split": spec.split,
        "shard_index": spec.global_index,
        "seed": f"{cfg.seed}/{spec.global_index}",
    }


def make_receipt(cfg: GenerationConfig, spec: ShardSpec, *, sha256: str, size: int) -> dict[str, Any]:
    """The receipt of shard ``spec`` written with checksum ``sha256`` and ``size`` bytes."""
    seed = shard_seed(cfg.seed, spec.global_index)
    first = spec.global_index * cfg.per_shard
    return {
        "split": spec.split,
        "index": spec.index,
        "global_index": spec.global_index,
        "path": spec.path,
        "n_trajectories": cfg.per_shard,
        "seed": {"entropy": seed.entropy, "spawn_key": list(seed.spawn_key)},
        "sha256": sha256,
        "bytes": size,
        "traj_id_first": first,
        "traj_id_last": first + cfg.per_shard - 1,
        "config_hash": cfg.content_hash(),
    }


def read_receipt(cfg: GenerationConfig, spec: ShardSpec, out: Path) -> tuple[dict[str, Any] | None, str | None]:
    """The receipt of ``spec`` if it is well-formed, else (None, why it is not); (None, None) if absent.

    Raises
    ------
    DatasetError
        The receipt is well-formed but made with another config: the folder holds another dataset.
    """
    rp = receipt_path(out, spec)
    try:
        receipt = read_json(rp, "a shard receipt")
        check(receipt, RECEIPT, "")
        check_shard_entry(receipt, "")
    except FileNotFoundError:
        return None, None
    except DatasetError as exc:
        return None, f"{exc}; its shard is made again"
    except ValueError as exc:
        return None, f"{rp} (a shard receipt) is malformed ({exc}); its shard is made again"
    if receipt["config_hash"] != cfg.content_hash():
        raise DatasetError(f"{out} holds shards of another dataset (config hash differs in {rp.name}); {FIX}")
    first = spec.global_index * cfg.per_shard
    want = {"path": spec.path, "split": spec.split, "index": spec.index, "global_index": spec.global_index,
            "n_trajectories": cfg.per_shard, "traj_id_first": first, "traj_id_last": first + cfg.per_shard - 1,
            "seed": {"entropy": cfg.seed, "spawn_key": [spec.global_index]}}  # fmt: skip
    wrong = [k for k, v in want.items() if receipt[k] != v]
    if wrong:
        return None, f"{rp} does not describe its shard ({wrong[0]} is {receipt[wrong[0]]!r}); its shard is made again"
    return receipt, None


def verified_receipt(
    cfg: GenerationConfig, spec: ShardSpec, out: Path, *, check_hash: bool = True, notes: list[str] | None = None
) -> dict[str, Any] | None:
    """The receipt of a finished shard whose file matches it, or None if the shard must be (re)made.

    A malformed receipt counts as none (``notes`` gets why); one of another config raises DatasetError.
    """
    receipt, problem = read_receipt(cfg, spec, out)
    if problem and notes is not None:
        notes.append(problem)
    if receipt is None or not (out / spec.path).is_file() or (out / spec.path).stat().st_size != receipt["bytes"]:
        return None
    if check_hash and sha256_of(out / spec.path) != receipt["sha256"]:
        return None
    return receipt
