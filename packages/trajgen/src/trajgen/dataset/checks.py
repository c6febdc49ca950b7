"""Reading trajgen's JSON files defensively: whatever a file holds (binary, another JSON type, missing keys,
wrong value types), the reader gets either checked data or one :class:`~trajgen.errors.DatasetError` line that
names the file, the key, what was expected and what was found."""

from __future__ import annotations

import json
import math
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np

from trajgen.config import GenerationConfig, from_dict
from trajgen.dataset.schema import READABLE_SCHEMA_VERSIONS
from trajgen.errors import ConfigError, DatasetError

# value kinds of the specs below
INT, NUM, STR, ANY = "an integer", "a number", "a string", "anything"
#: What :func:`check` checks a value against: a kind above, ``{key: spec}``, ``[spec]`` or ``{str: spec}``.
Spec = str | dict[Any, Any] | list[Any]


def describe_path(path: Path) -> str:
    """``which does not exist`` / ``which is a folder`` / ``which is a file``: how ``path`` differs from a want."""
    path = Path(path)
    if path.is_dir():
        return "which is a folder"
    if path.exists():
        return "which is a file" if path.is_file() else "which is not a regular file"
    return "which does not exist"


def read_json(path: Path, what: str) -> Any:
    """The parsed JSON in ``path``; DatasetError ``PATH (WHAT) is corrupted (why)`` if it cannot be parsed.

    Raises FileNotFoundError if there is no such file, so that callers can tell "missing" from "corrupted".
    """
    path = Path(path)
    if path.is_dir():
        raise DatasetError(f"{path} ({what}): expected a file, got a folder")
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise
    except OSError as exc:
        raise DatasetError(f"{path} ({what}) cannot be read: {exc.strerror or exc}") from None
    try:
        return json.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise DatasetError(f"{path} ({what}) is corrupted (not UTF-8 text)") from None
    except json.JSONDecodeError as exc:
        raise DatasetError(f"{path} ({what}) is corrupted (not valid JSON: {exc})") from None


def _kind_ok(value: Any, kind: str) -> bool:
    if kind is ANY:
        return True
    if kind is STR:
        return isinstance(value, str)
    if isinstance(value, bool):
        return False
    if kind is INT:
        return isinstance(value, int)
    return isinstance(value, (int, float))  # NUM: NaN allowed (the coverage of an empty grid is NaN)


def check(value: Any, spec: Spec, where: str) -> None:
    """Raise ``ValueError("WHERE: expected X, got Y")`` unless ``value`` matches ``spec``.

    ``spec`` is a kind (INT, NUM, STR, ANY), a dict of required keys → specs (extra keys are allowed, for
    forward compatibility), ``[spec]`` for a list of items, or ``{str: spec}`` for a mapping of any keys.
    """
    at = f"{where}: " if where else ""
    if isinstance(spec, str):
        if not _kind_ok(value, spec):
            raise ValueError(f"{at}expected {spec}, got {_short(value)}")
        return
    if isinstance(spec, list):
        if not isinstance(value, list):
            raise ValueError(f"{at}expected a list, got {_short(value)}")
        for i, item in enumerate(value):
            check(item, spec[0], f"{where}[{i}]")
        return
    if not isinstance(value, dict):
        raise ValueError(f"{at}expected a JSON object, got {_short(value)}")
    if set(spec) == {str}:
        for key, item in value.items():
            check(item, spec[str], f"{where}.{key}")
        return
    missing = [k for k in spec if k not in value]
    if missing:
        raise ValueError(f"{at}expected the key(s) {', '.join(missing)}, got none")
    for key, sub in spec.items():
        check(value[key], sub, f"{where}.{key}" if where else key)


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


SHARD_ENTRY = {
    "split": STR,
    "index": INT,
    "global_index": INT,
    "path": STR,
    "n_trajectories": INT,
    "seed": {"entropy": INT, "spawn_key": [INT]},
    "sha256": STR,
    "bytes": INT,
    "traj_id_first": INT,
    "traj_id_last": INT,
}
RECEIPT = {**SHARD_ENTRY, "config_hash": STR}
MANIFEST = {
    "schema_version": INT,
    "dataset_version": STR,
    "name": STR,
    "created_utc": STR,
    "versions": {str: STR},
    "config": ANY,  # checked by building the GenerationConfig
    "config_hash": STR,
    "dt": NUM,
    "T": INT,
    "seed": INT,
    "format": STR,
    "backend": STR,
    "arena": {"side_m": NUM, "xmin": NUM, "xmax": NUM, "ymin": NUM, "ymax": NUM},
    "fields": {str: {"dtype": STR, "shape": [ANY]}},
    "splits": {str: {"n_shards": INT, "n_trajectories": INT}},
    "shards": [SHARD_ENTRY],
    "coverage": {
        "bins": INT,
        "reachable_half_width_m": NUM,
        "n_samples": INT,
        "cv": NUM,
        "min_over_mean": NUM,
        "max_over_mean": NUM,
        "near_wall_m": NUM,
        "fraction_near_wall": NUM,
        "counts_xy": [[NUM]],
    },
}


def _safe_relative(path: str) -> bool:
    p = PurePosixPath(path)
    return bool(path) and not p.is_absolute() and ".." not in p.parts and "\\" not in path


def check_shard_entry(entry: dict, where: str) -> None:
    """The checks beyond types: a relative path inside the folder, a sha256 of 64 hex digits."""
    where = f"{where}." if where else ""
    if not _safe_relative(entry["path"]):
        raise ValueError(f"{where}path: expected a path relative to the dataset folder, got {entry['path']!r}")
    sha = entry["sha256"]
    if len(sha) != 64 or any(c not in "0123456789abcdef" for c in sha):
        raise ValueError(f"{where}sha256: expected 64 hexadecimal digits, got {_short(sha)}")


def check_manifest_values(m: dict) -> None:
    """Types (:data:`MANIFEST`) and the values readers rely on; ValueError naming the first bad key."""
    check(m, MANIFEST, "")
    if m["format"] not in ("parquet", "hdf5"):
        raise ValueError(f"format: expected 'parquet' or 'hdf5', got {_short(m['format'])}")
    if not math.isfinite(m["dt"]) or m["dt"] <= 0 or m["T"] <= 0:
        raise ValueError(f"dt and T: expected positive values, got dt={m['dt']!r}, T={m['T']!r}")
    for split in m["splits"]:
        if split not in ("train", "eval"):
            raise ValueError(f"splits: expected the splits train and eval, got {_short(split)}")
    for name, spec in m["fields"].items():
        try:
            np.dtype(spec["dtype"])
        except (TypeError, ValueError):
            raise ValueError(f"fields.{name}.dtype: expected a numpy dtype name, got {_short(spec['dtype'])}") from None
        for s in spec["shape"]:
            if s != "T" and not (isinstance(s, int) and not isinstance(s, bool) and s >= 0):
                raise ValueError(f"fields.{name}.shape: expected sizes (integers or \"T\"), got {_short(spec['shape'])}")
    for i, entry in enumerate(m["shards"]):
        check_shard_entry(entry, f"shards[{i}]")


def manifest_problem(out: Path) -> tuple[dict | None, str | None]:
    """``(manifest, None)`` for a sound ``DIR/manifest.json`` (its ``config`` made complete), ``(None, why)``
    for a corrupted or malformed one, ``(None, None)`` if there is none."""
    path = Path(out) / "manifest.json"
    try:
        m = read_json(path, "the manifest")
    except FileNotFoundError:
        return None, None
    except DatasetError as exc:
        return None, str(exc)
    if not isinstance(m, dict):
        return None, f"{path}: expected a JSON object, got {type(m).__name__}"
    version = m.get("schema_version")
    if version not in READABLE_SCHEMA_VERSIONS or isinstance(version, bool):
        return None, (f"{path}: expected schema_version {' or '.join(map(str, READABLE_SCHEMA_VERSIONS))}, got "
                      f"{_short(version)}; a newer trajgen wrote it")
    if version >= 2 and not isinstance(m.get("geometry"), dict):
        return None, f"{path}: expected the arena's geometry object (schema_version 2), got {_short(m.get('geometry'))}"
    missing = [k for k in MANIFEST if k not in m]
    if missing:
        return None, f"{path} lacks the key(s) {', '.join(missing)}"
    try:
        check_manifest_values(m)
        m["config"] = from_dict(GenerationConfig, m["config"]).to_dict()
    except ConfigError as exc:
        return None, f"{path} is malformed (config: {exc})"
    except ValueError as exc:
        return None, f"{path} is malformed ({exc})"
    return m, None
