"""Reading trajectory datasets through the file contract of ``datasets/FORMAT.md`` (schema version 1).

Only ``manifest.json`` and the shard files are used; ``trajgen`` is never imported. Every array comes back as a
NumPy array with the trajectory as the first axis.
"""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from slgcm.errors import DatasetError

__all__ = [
    "SUPPORTED_SCHEMA_VERSIONS",
    "TRAINING_FIELDS",
    "Manifest",
    "ShardInfo",
    "read_manifest",
    "read_shard",
    "iter_shard_blocks",
    "shard_rows",
    "verify_checksums",
    "verify_shard",
    "check_values",
]

SUPPORTED_SCHEMA_VERSIONS = (1,)
#: The fields a training batch needs; ``ego_vel`` may be replaced by another (T, 3) field such as ``odom_ego_vel``.
TRAINING_FIELDS = ("init_pos", "init_hd", "ego_vel", "target_pos", "target_hd")


@dataclass(frozen=True)
class ShardInfo:
    """One entry of the manifest's ``shards`` list.

    Attributes
    ----------
    split : str
        ``"train"`` or ``"eval"``.
    index : int
        Index of the shard within its split.
    path : pathlib.Path
        Absolute path of the shard file (``.parquet`` or ``.h5``).
    n_trajectories : int
        Number of trajectories in the shard.
    sha256 : str or None
        Hex digest recorded by the writer.
    """

    split: str
    index: int
    path: Path
    n_trajectories: int
    sha256: str | None


@dataclass(frozen=True)
class Manifest:
    """The parts of ``manifest.json`` that slgcm uses.

    Attributes
    ----------
    root : pathlib.Path
        Dataset directory.
    raw : dict
        The whole manifest as read.
    T : int
        Steps per trajectory.
    dt : float
        Step duration (s).
    extent : numpy.ndarray of shape (2, 2)
        Arena bounds in metres, ``[[xmin, xmax], [ymin, ymax]]``.
    fields : dict
        Field name to ``{"dtype", "shape"}``.
    shards : tuple of ShardInfo
        Every shard, in manifest order.
    """

    root: Path
    raw: dict
    T: int
    dt: float
    extent: np.ndarray
    fields: dict
    shards: tuple[ShardInfo, ...]

    @property
    def side_m(self) -> float:
        """Arena side length (m), the larger of the two extents."""
        return float(max(np.diff(self.extent, axis=1)))

    def split_shards(self, split: str) -> list[ShardInfo]:
        """Shards of one split, ordered by their index within the split."""
        out = sorted((s for s in self.shards if s.split == split), key=lambda s: s.index)
        if not out:
            have = sorted({s.split for s in self.shards})
            raise DatasetError(
                f"expected split {split!r} in {self.root}/manifest.json, got only {have}; pick one of those"
            )
        return out

    def n_trajectories(self, split: str) -> int:
        """Total number of trajectories in ``split``."""
        return sum(s.n_trajectories for s in self.split_shards(split))


def read_manifest(root: str | Path) -> Manifest:
    """Read and check ``root/manifest.json``.

    Parameters
    ----------
    root : str or pathlib.Path
        Dataset directory written by ``trajgen`` (or any writer that follows ``datasets/FORMAT.md``).

    Returns
    -------
    Manifest

    Raises
    ------
    DatasetError
        When the directory or manifest is missing (the dataset is incomplete until the manifest is written), when
        ``schema_version`` is not one this reader knows, or when a required key is absent.
    """
    root = Path(root).expanduser().resolve()
    path = root / "manifest.json"
    if not root.is_dir():
        what = "which is a file" if root.exists() else "which does not exist"
        raise DatasetError(f"expected a dataset directory, got {str(root)!r} {what}; check the dataset path "
                           "(data.root for slgcm-train)")
    if not path.is_file():
        got = "a folder" if path.exists() else "none"
        raise DatasetError(
            f"expected {path} (written last by the generator), got {got}; the dataset is incomplete or "
            "data.root points to the wrong folder"
        )
    try:
        raw = json.loads(path.read_bytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DatasetError(f"expected valid UTF-8 JSON in {path}, got {type(exc).__name__}: {exc}; the manifest "
                           f"is damaged: `trajgen manifest {root}` writes it again from the shards") from None
    except OSError as exc:
        raise DatasetError(f"expected a readable {path}, got {exc.strerror or exc}") from None
    if not isinstance(raw, dict):
        raise DatasetError(f"expected a JSON object in {path}, got {type(raw).__name__}")
    version = raw.get("schema_version")
    if version not in SUPPORTED_SCHEMA_VERSIONS or isinstance(version, bool):
        raise DatasetError(
            f"expected schema_version in {list(SUPPORTED_SCHEMA_VERSIONS)}, got {version!r} in {path}; "
            "upgrade slgcm or regenerate the dataset with a matching trajgen"
        )
    for key in ("T", "dt", "arena", "fields", "shards"):
        if key not in raw:
            raise DatasetError(f"expected key {key!r} in {path}, got keys {sorted(raw)}")
    try:
        return _parse_manifest(root, raw)
    except _Malformed as exc:
        raise DatasetError(f"expected {exc} in {path}; the manifest is damaged or not in the datasets/FORMAT.md "
                           f"layout (`trajgen manifest {root}` writes a trajgen manifest again)") from None


class _Malformed(Exception):
    """A manifest value of the wrong type or range (the message says what was expected)."""


def _number(raw: dict, key: str, kind: type, *, positive: bool = True):
    v = raw.get(key)
    ok = (isinstance(v, (int, float)) and not isinstance(v, bool) and bool(np.isfinite(v))
          and (kind is not int or float(v) == int(v)) and not (positive and v <= 0))
    if not ok:
        raise _Malformed(f"{'a positive ' if positive else 'a '}{kind.__name__} {key!r}, got {v!r}")
    return kind(v)


def _parse_manifest(root: Path, raw: dict) -> Manifest:
    T, dt = _number(raw, "T", int), _number(raw, "dt", float)
    arena = raw["arena"]
    if not isinstance(arena, dict):
        raise _Malformed(f"'arena' to be an object with xmin/xmax/ymin/ymax, got {arena!r}")
    bounds = [_number(arena, k, float, positive=False) for k in ("xmin", "xmax", "ymin", "ymax")]
    extent = np.array([bounds[:2], bounds[2:]], dtype=np.float64)
    if not (extent[:, 0] < extent[:, 1]).all():
        raise _Malformed(f"arena bounds with xmin < xmax and ymin < ymax, got {arena}")
    fields = raw["fields"]
    if not isinstance(fields, dict) or not all(
            isinstance(f, dict) and isinstance(f.get("shape"), list)
            and all(d == "T" or (isinstance(d, int) and not isinstance(d, bool) and d >= 0) for d in f["shape"])
            for f in fields.values()):
        raise _Malformed(f"'fields' to map names to {{'dtype', 'shape'}} with shapes of integers and 'T', got "
                         f"{str(fields)[:80]}")
    if not isinstance(raw["shards"], list):
        raise _Malformed(f"'shards' to be a list, got {type(raw['shards']).__name__}")
    shards = []
    for i, s in enumerate(raw["shards"]):
        if not isinstance(s, dict):
            raise _Malformed(f"shards[{i}] to be an object, got {s!r}")
        split, rel, sha = s.get("split"), s.get("path"), s.get("sha256")
        if not isinstance(split, str) or not isinstance(rel, str) or not (sha is None or isinstance(sha, str)):
            raise _Malformed(f"shards[{i}] with a string 'split', 'path' and 'sha256', got {str(s)[:80]}")
        shards.append(ShardInfo(split=split, index=_number(s, "index", int, positive=False), path=root / rel,
                                n_trajectories=_number(s, "n_trajectories", int, positive=False), sha256=sha))
    return Manifest(root=root, raw=raw, T=T, dt=dt, extent=extent, fields=fields, shards=tuple(shards))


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
