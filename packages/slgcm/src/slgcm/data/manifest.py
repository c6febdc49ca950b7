"""A dataset's ``manifest.json`` read and checked against the file contract of ``datasets/FORMAT.md`` (schema 1).

Only the manifest and the shard files (:mod:`slgcm.data.shards`) are used; ``trajgen`` is never imported.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from slgcm.errors import DatasetError
from slgcm.model.geometry import Geometry, GeometryError, parse_geometry

__all__ = ["SUPPORTED_SCHEMA_VERSIONS", "TRAINING_FIELDS", "Manifest", "ShardInfo", "read_manifest"]

#: 1: an arena that is its bounding box (``arena``), with or without ``geometry``; 2: any arena, ``geometry`` required.
SUPPORTED_SCHEMA_VERSIONS = (1, 2)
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
    geometry : Geometry or None
        The arena's walls and free area (``datasets/FORMAT.md``, "Arena geometry"); None when the manifest has no
        ``geometry`` block (datasets made before it), and then the arena is the rectangle ``extent``.
    """

    root: Path
    raw: dict
    T: int
    dt: float
    extent: np.ndarray
    fields: dict
    shards: tuple[ShardInfo, ...]
    geometry: Geometry | None = None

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
        ``schema_version`` is not one this reader knows, when a required key is absent, or when the optional
        ``geometry`` block is malformed (:func:`slgcm.model.geometry.parse_geometry`).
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
    geometry = None
    if raw["schema_version"] >= 2 and raw.get("geometry") is None:
        raise _Malformed("the arena's 'geometry' object (schema_version 2: the arena is not its bounding box), got none")
    if raw.get("geometry") is not None:  # null is read as absent, as a writer with no geometry may put it
        try:
            geometry = parse_geometry(raw["geometry"], arena_extent=extent)
        except GeometryError as exc:
            raise _Malformed(str(exc)) from None
    return Manifest(root=root, raw=raw, T=T, dt=dt, extent=extent, fields=fields, shards=tuple(shards),
                    geometry=geometry)
