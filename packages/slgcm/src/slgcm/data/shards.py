"""Shards read through the file contract of ``datasets/FORMAT.md``: Parquet or HDF5, in blocks, each shard's
sha256 verified as it loads and its values checked. Every array comes back as a NumPy array with the trajectory as
the first axis."""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from slgcm.data.manifest import Manifest, ShardInfo
from slgcm.errors import DatasetError

__all__ = ["read_shard", "iter_shard_blocks", "shard_rows", "verify_checksums", "verify_shard", "check_values"]


def _field_shape(manifest: Manifest, name: str) -> tuple[int, ...]:
    if name not in manifest.fields:
        raise DatasetError(
            f"expected field {name!r} in the dataset, got {sorted(manifest.fields)}; "
            "choose data.velocity_field among them"
        )
    shape = manifest.fields[name]["shape"]
    return tuple(manifest.T if d == "T" else int(d) for d in shape)


def _parquet_column(table, name: str, shape: tuple[int, ...]) -> np.ndarray:
    col = table.column(name).combine_chunks()
    for _ in shape:
        col = col.flatten()
    # Zero copy where pyarrow allows it; the copy makes the array writable for torch.from_numpy.
    return np.array(col.to_numpy(zero_copy_only=False)).reshape((len(table), *shape))


def _check_suffix(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in (".parquet", ".h5"):
        raise DatasetError(f"expected a shard ending in .parquet or .h5, got {path.name}")
    if not path.is_file():
        raise DatasetError(f"expected shard file {path} listed in the manifest, got none; the dataset is incomplete")
    return suffix


def shard_rows(path: Path) -> int:
    """Number of trajectories stored in one shard file."""
    if _check_suffix(path) == ".parquet":
        import pyarrow.parquet as pq

        return pq.ParquetFile(path).metadata.num_rows
    import h5py

    with h5py.File(path, "r") as f:
        return int(f["traj_id"].shape[0])


def iter_shard_blocks(
    manifest: Manifest, shard: ShardInfo, fields: Sequence[str], block_rows: int = 1000, *, verify: bool = True
) -> Iterator[dict[str, np.ndarray]]:
    """Yield a shard in blocks of at most ``block_rows`` trajectories, so that memory stays bounded.

    Every block is checked by :func:`check_values` (finite values, positions inside the arena); with ``verify``
    the file's sha256 is first compared with the manifest's (:func:`verify_shard`).

    Parameters
    ----------
    manifest : Manifest
    shard : ShardInfo
    fields : sequence of str
        Field names (``datasets/FORMAT.md``).
    block_rows : int
        Maximum trajectories per block. Parquet shards are read by row group (1,000 trajectories by contract).
    verify : bool
        Check the shard's sha256 before reading it (about 0.9 ms per MB on one core: bench/slgcm_verify_cost.py).

    Yields
    ------
    dict of str to numpy.ndarray
        Each field with shape ``(n, *field_shape)``.
    """
    shapes = {name: _field_shape(manifest, name) for name in fields}
    suffix = _check_suffix(shard.path)
    if verify:
        verify_shard(manifest, shard)
    blocks = _parquet_blocks(shard.path, fields, shapes, block_rows) if suffix == ".parquet" else _h5_blocks(
        shard.path, fields, block_rows)
    try:
        for block in blocks:
            check_values(manifest, shard, block)
            yield block
    except (OSError, KeyError, ValueError, TypeError) as exc:
        raise DatasetError(_damaged(shard.path, exc)) from None
    except Exception as exc:  # pyarrow's ArrowException family
        if type(exc).__module__.startswith("pyarrow"):
            raise DatasetError(_damaged(shard.path, exc)) from None
        raise


def _damaged(path: Path, exc: BaseException) -> str:
    return (f"expected a readable shard at {path}, got {type(exc).__name__}: {exc}; the file is damaged or not in "
            "the datasets/FORMAT.md layout (data.verify=true checks every shard's sha256)")


#: Ground-truth position fields that must lie inside the arena (noisy odometry may drift outside it).
POSITION_FIELDS = ("init_pos", "target_pos")
#: How far outside the arena bounds a position may lie (m): float32 rounding and foreign writers' wall margins.
ARENA_TOLERANCE_M = 0.01


def _fix(manifest: Manifest) -> str:
    return (f"run `trajgen validate {manifest.root}` to list every bad shard; `trajgen generate` with the same "
            "options rewrites them")


def check_values(manifest: Manifest, shard: ShardInfo, block: dict[str, np.ndarray]) -> None:
    """Refuse a block with non-finite values or ground-truth positions outside the arena.

    A damaged shard whose checksum was not checked (``data.verify=false``, or a foreign dataset) would otherwise
    train silently on positions of 1e12 m. Positions may exceed the arena bounds by ``ARENA_TOLERANCE_M``.

    Raises
    ------
    DatasetError
        Naming the shard, the field, how many values are wrong and the worst one.
    """
    name = f"{shard.split}/{shard.path.name}"
    for key, arr in block.items():
        if arr.dtype.kind != "f":
            continue
        bad = ~np.isfinite(arr)
        if bad.any():
            raise DatasetError(f"expected finite values in {key!r} of shard {name}, got {int(bad.sum())} NaN or "
                               f"infinite; the shard is damaged: {_fix(manifest)}")
        if key in POSITION_FIELDS:
            lo, hi = manifest.extent[:, 0] - ARENA_TOLERANCE_M, manifest.extent[:, 1] + ARENA_TOLERANCE_M
            xy = arr.reshape(-1, 2)
            out = (xy < lo) | (xy > hi)
            if out.any():  # a flat test on the hot path; the per-position mask only for the message
                outside = out.any(axis=1)
                worst = float(np.abs(xy[outside]).max())
                raise DatasetError(
                    f"expected {key!r} inside the arena {manifest.extent.tolist()} m in shard {name}, got "
                    f"{int(outside.sum())} positions outside it (up to |{worst:.4g}| m); the shard is "
                    f"damaged or the manifest's arena is wrong: {_fix(manifest)}")


def verify_shard(manifest: Manifest, shard: ShardInfo) -> None:
    """Compare one shard file's sha256 with the manifest's.

    Raises
    ------
    DatasetError
        When the digests differ or the manifest has none, naming the shard and both digests.
    """
    name = f"{shard.split}/{shard.path.name}"
    if shard.sha256 is None:
        raise DatasetError(f"expected a sha256 for {name} in the manifest, got none; set data.verify=false "
                           "(slgcm-export/-eval: --no-verify) to read a dataset without checksums")
    digest = hashlib.sha256()
    with open(shard.path, "rb") as f:
        for chunk in iter(functools.partial(f.read, 1 << 22), b""):
            digest.update(chunk)
    if digest.hexdigest() != shard.sha256:
        raise DatasetError(
            f"expected sha256 {shard.sha256[:12]}... for shard {name}, got {digest.hexdigest()[:12]}...: the file "
            f"changed since it was written (a damaged disk or copy); {_fix(manifest)} (data.verify=false skips "
            "this check)")


def _parquet_blocks(path, fields, shapes, block_rows):
    import pyarrow.parquet as pq

    pf = pq.ParquetFile(path)
    for rg in range(pf.num_row_groups):
        table = pf.read_row_group(rg, columns=list(fields))
        for start in range(0, len(table), block_rows):
            part = table.slice(start, block_rows)
            yield {name: _parquet_column(part, name, shapes[name]) for name in fields}


def _h5_blocks(path, fields, block_rows):
    import h5py

    with h5py.File(path, "r") as f:
        n = int(f[fields[0]].shape[0])
        for start in range(0, n, block_rows):
            yield {name: np.asarray(f[name][start : start + block_rows]) for name in fields}


def read_shard(manifest: Manifest, shard: ShardInfo, fields: Sequence[str], *,
               verify: bool = True) -> dict[str, np.ndarray]:
    """Read all trajectories of one shard; see :func:`iter_shard_blocks` for the layout and the checks."""
    blocks = list(iter_shard_blocks(manifest, shard, fields, block_rows=1 << 30, verify=verify))
    if not blocks:
        return {name: np.zeros((0, *_field_shape(manifest, name)), np.float32) for name in fields}
    return {name: np.concatenate([b[name] for b in blocks]) for name in fields}


def verify_checksums(manifest: Manifest, split: str | None = None) -> None:
    """Compare every shard's sha256 with the manifest (:func:`verify_shard` on each, in manifest order).

    Raises
    ------
    DatasetError
        Naming the first shard whose digest differs.
    """
    shards = manifest.shards if split is None else manifest.split_shards(split)
    for shard in shards:
        verify_shard(manifest, shard)
