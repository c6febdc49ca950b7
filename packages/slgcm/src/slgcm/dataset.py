"""Reading trajectory datasets through the file contract of ``datasets/FORMAT.md`` (schema version 1).

Only ``manifest.json`` and the shard files are used; ``trajgen`` is never imported. Every array comes back as a
NumPy array with the trajectory as the first axis.
"""

from __future__ import annotations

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
        raise DatasetError(f"expected a dataset directory, got {str(root)!r} which does not exist; check the dataset path (data.root for slgcm-train)")
    if not path.is_file():
        raise DatasetError(
            f"expected {path} (written last by the generator), got none; the dataset is incomplete or "
            "data.root points to the wrong folder"
        )
    try:
        raw = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise DatasetError(f"expected valid JSON in {path}, got a parse error: {exc}") from None
    version = raw.get("schema_version")
    if version not in SUPPORTED_SCHEMA_VERSIONS:
        raise DatasetError(
            f"expected schema_version in {list(SUPPORTED_SCHEMA_VERSIONS)}, got {version!r} in {path}; "
            "upgrade slgcm or regenerate the dataset with a matching trajgen"
        )
    for key in ("T", "dt", "arena", "fields", "shards"):
        if key not in raw:
            raise DatasetError(f"expected key {key!r} in {path}, got keys {sorted(raw)}")
    arena = raw["arena"]
    try:
        extent = np.array(
            [[arena["xmin"], arena["xmax"]], [arena["ymin"], arena["ymax"]]], dtype=np.float64
        )
    except KeyError as exc:
        raise DatasetError(f"expected arena bounds xmin/xmax/ymin/ymax in {path}, got {arena}") from exc
    shards = tuple(
        ShardInfo(
            split=s["split"],
            index=int(s["index"]),
            path=root / s["path"],
            n_trajectories=int(s["n_trajectories"]),
            sha256=s.get("sha256"),
        )
        for s in raw["shards"]
    )
    return Manifest(
        root=root, raw=raw, T=int(raw["T"]), dt=float(raw["dt"]), extent=extent, fields=raw["fields"], shards=shards
    )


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
    manifest: Manifest, shard: ShardInfo, fields: Sequence[str], block_rows: int = 1000
) -> Iterator[dict[str, np.ndarray]]:
    """Yield a shard in blocks of at most ``block_rows`` trajectories, so that memory stays bounded.

    Parameters
    ----------
    manifest : Manifest
    shard : ShardInfo
    fields : sequence of str
        Field names (``datasets/FORMAT.md``).
    block_rows : int
        Maximum trajectories per block. Parquet shards are read by row group (1,000 trajectories by contract).

    Yields
    ------
    dict of str to numpy.ndarray
        Each field with shape ``(n, *field_shape)``.
    """
    shapes = {name: _field_shape(manifest, name) for name in fields}
    suffix = _check_suffix(shard.path)
    blocks = _parquet_blocks(shard.path, fields, shapes, block_rows) if suffix == ".parquet" else _h5_blocks(
        shard.path, fields, block_rows)
    try:
        yield from blocks
    except (OSError, KeyError, ValueError, TypeError) as exc:
        raise DatasetError(_damaged(shard.path, exc)) from None
    except Exception as exc:  # pyarrow's ArrowException family
        if type(exc).__module__.startswith("pyarrow"):
            raise DatasetError(_damaged(shard.path, exc)) from None
        raise


def _damaged(path: Path, exc: BaseException) -> str:
    return (f"expected a readable shard at {path}, got {type(exc).__name__}: {exc}; the file is damaged or not in "
            "the datasets/FORMAT.md layout (data.verify=true checks every shard's sha256)")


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


def read_shard(manifest: Manifest, shard: ShardInfo, fields: Sequence[str]) -> dict[str, np.ndarray]:
    """Read all trajectories of one shard; see :func:`iter_shard_blocks` for the layout."""
    blocks = list(iter_shard_blocks(manifest, shard, fields, block_rows=1 << 30))
    if not blocks:
        return {name: np.zeros((0, *_field_shape(manifest, name)), np.float32) for name in fields}
    return {name: np.concatenate([b[name] for b in blocks]) for name in fields}


def verify_checksums(manifest: Manifest, split: str | None = None) -> None:
    """Compare each shard's sha256 with the manifest.

    Raises
    ------
    DatasetError
        Naming the first shard whose digest differs, with both digests.
    """
    shards = manifest.shards if split is None else manifest.split_shards(split)
    for shard in shards:
        if shard.sha256 is None:
            raise DatasetError(f"expected a sha256 for {shard.path.name} in the manifest, got none")
        digest = hashlib.sha256()
        with open(shard.path, "rb") as f:
            for chunk in iter(lambda f=f: f.read(1 << 22), b""):
                digest.update(chunk)
        if digest.hexdigest() != shard.sha256:
            raise DatasetError(
                f"expected sha256 {shard.sha256} for {shard.path.name}, got {digest.hexdigest()}; "
                "the shard is corrupt: regenerate it (trajgen resumes and rewrites bad shards)"
            )
