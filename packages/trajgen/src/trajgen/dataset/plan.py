"""Which shards a dataset has, where each goes, which seed makes it, and where its receipt is."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from trajgen.config import GenerationConfig
from trajgen.dataset.shards import shard_name
from trajgen.errors import ConfigError

RECEIPTS = "_shards"  # the folder of the per-shard receipts and the saved config
CONFIG_FILE = f"{RECEIPTS}/config.json"  # the generation config, saved before the first shard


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


def receipt_path(out: Path, spec: ShardSpec) -> Path:
    """``DIR/_shards/NAME.json``: written after the shard, with its checksum."""
    return Path(out) / RECEIPTS / (spec.name + ".json")


def shard_lock_path(out: Path, spec: ShardSpec) -> Path:
    """``DIR/_shards/.NAME.lock``: held while the shard is made (see :mod:`trajgen.dataset.lock`)."""
    return Path(out) / RECEIPTS / f".{spec.name}.lock"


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
