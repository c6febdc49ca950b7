"""LightningDataModule serving the ``train`` and ``eval`` splits of a trajectory dataset.

Two modes:

- ``memory``: the split is read once into NumPy arrays and served by a seeded batch sampler (fast, exact
  reshuffling every epoch).
- ``stream``: shards are read one buffer of ``shuffle_shards`` shards at a time, with the shard order reshuffled
  every epoch and the trajectories permuted within the buffer, so memory stays bounded whatever the split size.

Both split the data between DDP ranks (each rank sees its own part) and, in ``stream`` mode, between DataLoader
workers; HDF5 files are opened only inside the worker that reads them.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterator
from typing import Any, cast

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, IterableDataset, Sampler, get_worker_info

from slgcm.data.inputs import check_velocity_input, check_window_steps, to_batch, window_starts
from slgcm.data.manifest import TRAINING_FIELDS, Manifest, read_manifest
from slgcm.data.shards import read_shard
from slgcm.errors import ConfigError

__all__ = ["TrajectoryDataModule", "BatchIndexSampler", "ArrayBatches", "ShardStream"]

_BYTES_PER_FLOAT = 4


class BatchIndexSampler(Sampler):
    """Yield arrays of trajectory indices, one per batch, for this DDP rank.

    Parameters
    ----------
    n : int
        Trajectories in the split.
    batch_size : int
    shuffle : bool
        Permute anew every epoch (seeded by ``seed`` and the epoch), else keep file order.
    seed : int
    drop_last : bool
        Drop the last incomplete batch (training); keep it for evaluation.
    rank, world_size : int
        Every rank gets the same number of batches from its own part of the permutation, as DDP requires.
    window_steps, T : int or None
        With both given, yield ``(indices, starts)`` instead: the first step of each trajectory's K-step window,
        uniform on 0..T-K and a function of ``(seed, epoch)`` and the trajectory index only (one draw per epoch for
        the whole split), so a resumed pass gets the windows of the uninterrupted one.
    """

    def __init__(self, n, batch_size, *, shuffle, seed, drop_last, rank=0, world_size=1, window_steps=None, T=None):
        self.n, self.batch_size, self.shuffle, self.seed = n, batch_size, shuffle, seed
        self.drop_last, self.rank, self.world_size = drop_last, rank, world_size
        self.window_steps, self.T = window_steps, T
        self.epoch = 0
        #: batches of the current epoch to leave out once (set by a resumed loader; reset after one pass)
        self.skip = 0

    def set_epoch(self, epoch: int) -> None:
        """Called by Lightning before each epoch."""
        self.epoch = epoch

    def _rank_indices(self) -> np.ndarray:
        if self.shuffle:
            order = np.random.default_rng([self.seed, self.epoch]).permutation(self.n)
        else:
            order = np.arange(self.n)
        per_rank = self.n // self.world_size if self.drop_last else math.ceil(self.n / self.world_size)
        part = order[self.rank * per_rank : (self.rank + 1) * per_rank]
        return part

    def __iter__(self) -> Iterator[np.ndarray | tuple[np.ndarray, np.ndarray]]:
        # Eager: the epoch and skip are read now, not at the first next(), so a later set_epoch (Lightning calls
        # it after the first iter() of a fit) cannot change a pass that has already begun.
        idx = self._rank_indices()
        stop = len(idx) - len(idx) % self.batch_size if self.drop_last else len(idx)
        skip, self.skip = self.skip, 0
        batches: list[Any] = [idx[start : start + self.batch_size]
                              for start in range(skip * self.batch_size, stop, self.batch_size)]
        if self.window_steps is None or self.T is None:
            return iter(batches)
        starts = self.window_starts()
        return iter([(b, starts[b]) for b in batches])

    def window_starts(self) -> np.ndarray:
        """(n,) int64: this epoch's window start of every trajectory of the split (windows only)."""
        assert self.window_steps is not None and self.T is not None
        return window_starts(np.random.default_rng([self.seed, self.epoch, 3]), self.n, self.T, self.window_steps)

    def __len__(self) -> int:
        n = len(self._rank_indices())
        return n // self.batch_size if self.drop_last else math.ceil(n / self.batch_size)


class ArrayBatches(Dataset):
    """In-memory split; ``dataset[index_array]`` returns a whole batch (no per-item collation), and
    ``dataset[(index_array, starts)]`` the windows of ``window_steps`` steps starting there."""

    def __init__(self, arrays: dict[str, np.ndarray], velocity_field: str = "ego_vel",
                 velocity_input: str = "egocentric", window_steps: int | None = None):
        self.arrays = arrays
        self.velocity_field, self.velocity_input, self.window_steps = velocity_field, velocity_input, window_steps

    def __len__(self) -> int:
        return len(next(iter(self.arrays.values())))

    def __getitem__(self, idx) -> dict[str, torch.Tensor]:
        starts = None
        if isinstance(idx, tuple):
            idx, starts = idx
        return to_batch({k: v[idx] for k, v in self.arrays.items()}, self.velocity_field, self.velocity_input,
                         starts, self.window_steps)


class ShardStream(IterableDataset):
    """Stream batches from the shards of one split with bounded memory.

    The shard order is a permutation seeded by ``(seed, epoch)``; shards are split first between DDP ranks
    (truncated to a multiple of the world size so every rank runs the same number of steps), then between
    workers. Each worker reads ``shuffle_shards`` shards at a time, permutes their trajectories and yields batches.
    With ``window_steps`` K, each batch is one K-step window per trajectory, the starts drawn from a generator of
    its own seeded by ``(seed, epoch, 3, rank, worker)`` (the permutation's draws are unchanged).
    """

    def __init__(self, manifest: Manifest, split: str, fields, batch_size: int, *, shuffle: bool, seed: int,
                 drop_last: bool, shuffle_shards: int = 2, velocity_field: str = "ego_vel",
                 rank: int = 0, world_size: int = 1, verify: bool = True, velocity_input: str = "egocentric",
                 window_steps: int | None = None):
        self.manifest, self.split, self.fields, self.verify = manifest, split, tuple(fields), verify
        self.batch_size, self.shuffle, self.seed, self.drop_last = batch_size, shuffle, seed, drop_last
        self.shuffle_shards, self.velocity_field = max(1, shuffle_shards), velocity_field
        self.rank, self.world_size = rank, world_size
        self.velocity_input, self.window_steps = velocity_input, window_steps
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def n_batches(self, epoch: int, n_workers: int = 1) -> int:
        """Batches this rank yields in ``epoch`` with ``n_workers`` DataLoader workers (0 workers count as 1)."""
        total = 0
        for w in range(n_workers):
            rows = sum(s.n_trajectories for s in self._my_shards(w, n_workers, epoch))
            total += rows // self.batch_size if self.drop_last else math.ceil(rows / self.batch_size)
        return total

    def _my_shards(self, worker: int, n_workers: int, epoch: int | None = None):
        shards = self.manifest.split_shards(self.split)
        if self.shuffle:
            order = np.random.default_rng([self.seed, self.epoch if epoch is None else epoch, 1]).permutation(len(shards))
            shards = [shards[i] for i in order]
        if self.drop_last:
            shards = shards[: len(shards) - len(shards) % self.world_size]
        return shards[self.rank :: self.world_size][worker::n_workers]

    def __iter__(self) -> Iterator[dict[str, torch.Tensor]]:
        info = get_worker_info()
        worker, n_workers = (0, 1) if info is None else (info.id, info.num_workers)
        shards = self._my_shards(worker, n_workers)
        rng = np.random.default_rng([self.seed, self.epoch, 2, self.rank, worker])
        wrng = np.random.default_rng([self.seed, self.epoch, 3, self.rank, worker])
        K, T = self.window_steps, self.manifest.T

        def batch(arrays: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
            n = len(arrays[self.fields[0]])
            starts = None if K is None else window_starts(wrng, n, T, K)
            return to_batch(arrays, self.velocity_field, self.velocity_input, starts, K)

        carry: dict[str, np.ndarray] | None = None
        for start in range(0, len(shards), self.shuffle_shards):
            parts = [read_shard(self.manifest, s, self.fields, verify=self.verify)
                     for s in shards[start : start + self.shuffle_shards]]
            if carry is not None:
                parts.insert(0, carry)
            buf = {k: np.concatenate([p[k] for p in parts]) for k in self.fields}
            n = len(buf[self.fields[0]])
            order = rng.permutation(n) if self.shuffle else np.arange(n)
            full = n - n % self.batch_size
            for b in range(0, full, self.batch_size):
                sel = order[b : b + self.batch_size]
                yield batch({k: v[sel] for k, v in buf.items()})
            rest = order[full:]
            carry = {k: v[rest] for k, v in buf.items()} if len(rest) else None
        if carry is not None and not self.drop_last:
            yield batch(carry)


class _EpochLoader(DataLoader):
    """A DataLoader whose data order is a function of ``(seed, global batch index)`` only, so resuming is exact.

    Every ``iter()`` asks ``batches_fn`` how many training batches were already trained on (Lightning's
    ``batch_progress.total.processed``, restored from a checkpoint), finds the data epoch and the position within it
    (``n_batches_fn(epoch)`` batches per epoch) and starts there. A run resumed in the middle of an epoch therefore
    continues with exactly the batches the uninterrupted run would have used, whatever Lightning's own epoch
    counter says (a run stopped by ``max_steps`` counts its last, partial epoch as finished). Without ``batches_fn``
    (evaluation) it simply passes ``epoch_fn()`` to the sampler or dataset.
    """

    def __init__(self, *args, epoch_fn, batches_fn=None, n_batches_fn=None, constant=False, **kwargs):
        super().__init__(*args, **kwargs)
        self._epoch_fn, self._batches_fn, self._n_batches_fn = epoch_fn, batches_fn, n_batches_fn
        self._constant = constant

    # Lightning treats a loader with these two methods as resumable (no "not resumable" warning); the position is
    # recomputed from the restored step counters, so there is nothing else to store.
    def state_dict(self) -> dict:
        return {"batches_done": int((self._batches_fn() if self._batches_fn else 0) or 0)}

    def load_state_dict(self, state: dict) -> None:
        pass

    def position(self) -> tuple[int | None, int]:
        """(data epoch, batches of it already used) for the next iteration; epoch None: leave it as set."""
        if self._batches_fn is None:
            return self._epoch_fn(), 0
        done, epoch = self._batches_fn(), 0
        if done is None:
            return None, 0
        done = int(done)
        while True:
            n = int(self._n_batches_fn(epoch))
            if n <= 0 or done < n:
                return epoch, max(0, done)
            if self._constant:  # every epoch has n batches (memory mode): jump
                return epoch + done // n, done % n
            done, epoch = done - n, epoch + 1

    def __iter__(self):
        epoch, skip = self.position()
        sampler = self.sampler
        if isinstance(sampler, BatchIndexSampler):  # memory mode: the sampler shuffles
            if epoch is not None:
                sampler.set_epoch(epoch)
            sampler.skip = skip
            return super().__iter__()
        if epoch is not None:  # stream mode: the dataset shuffles its shards
            cast(ShardStream, self.dataset).set_epoch(epoch)
        it = super().__iter__()
        for _ in range(skip):
            if next(it, None) is None:
                break
        return it


class TrajectoryDataModule(L.LightningDataModule):
    """Serve the ``train`` and ``eval`` splits of a dataset directory.

    Parameters
    ----------
    root : str
        Dataset directory (``data.root=DIR`` on the command line).
    batch_size : int
        Trajectories per training batch (per DDP rank).
    eval_batch_size : int
        Trajectories per evaluation batch.
    mode : {"auto", "memory", "stream"}
        ``auto`` loads a split into memory when it takes less than ``memory_limit_mb``, else streams it.
    memory_limit_mb : float
        Threshold (MiB) for ``auto``.
    num_workers : int
        DataLoader worker processes (the loader is rarely the bottleneck; 0 is usually fastest on 2 cores).
    shuffle_shards : int
        Shards mixed together in one shuffle buffer in ``stream`` mode.
    velocity_field : str
        The (T, 3) input field, ``ego_vel`` or ``odom_ego_vel`` (noisy odometry) when the dataset has it.
    verify : bool
        Check each shard's sha256 against the manifest as it is loaded (on by default). It costs about 0.9 ms
        per MB (bench/slgcm_verify_cost.py) for each load: once per run in ``memory`` mode, every epoch in
        ``stream`` mode. Values are checked whatever this says: finite, and positions inside the arena.
    seed : int
        Seed of the shuffling; the data order is a function of ``(seed, epoch)`` only.
    train_split, eval_split : str
        Split names.
    max_train_trajectories, max_eval_trajectories : int or None
        Use only the first n trajectories (in file order) of a split; memory mode only.
    window_steps : int or None
        Train on one random window of K steps per trajectory and epoch instead of whole trajectories (None, the
        default); 1 <= K <= T. The initial pose is the pose just before the window (:mod:`slgcm.data.inputs`);
        the starts are uniform on 0..T-K and reproducible from ``seed`` and the epoch. Evaluation is unchanged.
    velocity_input : {"egocentric", "allocentric", "egocentric+heading"}
        What the network reads each step (3, 2 or 5 values; :mod:`slgcm.data.inputs`), in training and evaluation.
    """

    def __init__(self, root: str, batch_size: int = 10, eval_batch_size: int = 500, mode: str = "auto",
                 memory_limit_mb: float = 1024.0, num_workers: int = 0, shuffle_shards: int = 2,
                 velocity_field: str = "ego_vel", verify: bool = True, seed: int = 0,
                 train_split: str = "train", eval_split: str = "eval",
                 max_train_trajectories: int | None = None, max_eval_trajectories: int | None = None,
                 window_steps: int | None = None, velocity_input: str = "egocentric"):
        super().__init__()
        if mode not in ("auto", "memory", "stream"):
            raise ConfigError(f"expected data.mode in auto/memory/stream, got {mode!r}")
        if batch_size < 1 or eval_batch_size < 1:
            raise ConfigError(f"expected batch sizes >= 1, got {batch_size} and {eval_batch_size}")
        if seed is None:
            raise ConfigError("expected an integer data.seed, got None; set seed=... (0 is fine)")
        self.root, self.batch_size, self.eval_batch_size, self.mode = root, batch_size, eval_batch_size, mode
        self.memory_limit_mb, self.num_workers, self.shuffle_shards = memory_limit_mb, num_workers, shuffle_shards
        self.velocity_field, self.verify, self.seed = velocity_field, verify, int(seed)
        self.train_split, self.eval_split = train_split, eval_split
        self.max_trajectories = {train_split: max_train_trajectories, eval_split: max_eval_trajectories}
        self.velocity_input = check_velocity_input(velocity_input)
        self.manifest = read_manifest(root)
        self.window_steps = check_window_steps(window_steps, self.manifest.T)
        self.fields = tuple(velocity_field if f == "ego_vel" else f for f in TRAINING_FIELDS)
        self._arrays: dict[str, dict[str, np.ndarray]] = {}

    @property
    def extent(self) -> np.ndarray:
        """Arena bounds ``[[xmin, xmax], [ymin, ymax]]`` (m) from the manifest."""
        return self.manifest.extent

    def split_mode(self, split: str) -> str:
        """``memory`` or ``stream`` for this split."""
        if self.mode != "auto":
            return self.mode
        floats = sum(int(np.prod([self.manifest.T if d == "T" else int(d)
                                  for d in self.manifest.fields[f]["shape"]] or [1])) for f in self.fields)
        n = self.manifest.n_trajectories(split)
        limit = self.max_trajectories.get(split)
        n = min(n, limit) if limit else n
        return "memory" if n * floats * _BYTES_PER_FLOAT < self.memory_limit_mb * 2**20 else "stream"

    def load_split(self, split: str) -> dict[str, np.ndarray]:
        """Read a whole split into memory (cached)."""
        if split not in self._arrays:
            parts, have, limit = [], 0, self.max_trajectories.get(split)
            for shard in self.manifest.split_shards(split):
                parts.append(read_shard(self.manifest, shard, self.fields, verify=self.verify))
                have += shard.n_trajectories
                if limit and have >= limit:
                    break
            arrays = {k: np.concatenate([p[k] for p in parts]) for k in self.fields}
            if limit:
                arrays = {k: v[:limit] for k, v in arrays.items()}
            self._arrays[split] = arrays
        return self._arrays[split]

    def _rank(self) -> tuple[int, int]:
        trainer = getattr(self, "trainer", None)
        if trainer is None:
            return 0, 1
        return trainer.global_rank, trainer.world_size

    def _epoch(self) -> int:
        trainer = getattr(self, "trainer", None)
        return 0 if trainer is None else int(trainer.current_epoch)

    def _batches_done(self) -> int | None:
        """Training batches already trained on in this run (restored from the checkpoint on resume).

        ``None`` outside a Trainer: the loader then keeps whatever epoch ``set_epoch`` gave its sampler.
        """
        trainer = getattr(self, "trainer", None)
        if trainer is None:
            return None
        return int(trainer.fit_loop.epoch_loop.batch_progress.total.processed)

    def _loader(self, split: str, batch_size: int, train: bool) -> DataLoader:
        rank, world = self._rank()
        common: dict[str, Any] = dict(num_workers=self.num_workers, pin_memory=False)
        if self.split_mode(split) == "memory":
            arrays = self.load_split(split)
            n = len(arrays[self.fields[0]])
            if train and n < batch_size * world:
                raise ConfigError(
                    f"expected at least batch_size x world_size = {batch_size * world} training trajectories, "
                    f"got {n}; lower data.batch_size or use a larger dataset"
                )
            window = self.window_steps if train else None
            sampler = BatchIndexSampler(n, batch_size, shuffle=train, seed=self.seed, drop_last=train,
                                        rank=rank, world_size=world, window_steps=window, T=self.manifest.T)
            batches = ArrayBatches(arrays, self.velocity_field, self.velocity_input, window)
            if not train:
                return DataLoader(batches, sampler=sampler, batch_size=None,
                                  persistent_workers=self.num_workers > 0, **common)
            return _EpochLoader(batches, sampler=sampler, batch_size=None,
                                persistent_workers=self.num_workers > 0, epoch_fn=self._epoch,
                                batches_fn=self._batches_done, n_batches_fn=lambda epoch: len(sampler), constant=True,
                                **common)
        if self.max_trajectories.get(split):
            warnings.warn("max_*_trajectories is ignored in stream mode", stacklevel=2)
        stream = ShardStream(self.manifest, split, self.fields, batch_size, shuffle=train, seed=self.seed,
                             drop_last=train, shuffle_shards=self.shuffle_shards,
                             velocity_field=self.velocity_field, rank=rank, world_size=world, verify=self.verify,
                             velocity_input=self.velocity_input, window_steps=self.window_steps if train else None)
        # Workers must not persist: each epoch they need a fresh copy of the dataset carrying the new epoch.
        return _EpochLoader(stream, batch_size=None, epoch_fn=self._epoch,
                            batches_fn=self._batches_done if train else None,
                            n_batches_fn=lambda epoch: stream.n_batches(epoch, max(1, self.num_workers)), **common)

    def train_dataloader(self) -> DataLoader:
        return self._loader(self.train_split, self.batch_size, train=True)

    def val_dataloader(self) -> DataLoader:
        return self._loader(self.eval_split, self.eval_batch_size, train=False)

    def test_dataloader(self) -> DataLoader:
        return self.val_dataloader()
