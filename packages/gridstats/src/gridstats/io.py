"""Activations files in (``.npy``, ``.npz``, HDF5, Parquet) and score tables out (Parquet, CSV).

The keys are documented in docs/gridstats.md, section "Activations files".
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ._validation import GridstatsInputError, check_extent, warn

__all__ = ["read_activations", "write_table", "write_bytes", "KEYS"]

KEYS = ("activations", "positions", "headings")
SUFFIXES = (".npy", ".npz", ".h5", ".hdf5", ".parquet")


def _decode(v):
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.ndarray) and v.shape == ():
        v = v.item()
        return v.decode() if isinstance(v, bytes) else v
    return v


def _parse_config(v, path):
    if v is None:
        return None
    v = _decode(v)
    if isinstance(v, dict):
        return v
    try:
        return json.loads(v)
    except (TypeError, ValueError):
        raise GridstatsInputError(f"{path}: expected 'config' to be a JSON string, got {str(v)[:60]!r}") from None


def _stored_member(path, info):
    """Memory-map an uncompressed .npy member of a zip archive, or return None."""
    import struct
    import zipfile

    if info.compress_type != zipfile.ZIP_STORED:
        return None
    with open(path, "rb") as f:
        f.seek(info.header_offset)
        head = f.read(30)
        if head[:4] != b"PK\x03\x04":
            return None
        name_len, extra_len = struct.unpack("<HH", head[26:30])
        start = info.header_offset + 30 + name_len + extra_len
        f.seek(start)
        version = np.lib.format.read_magic(f)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
        elif version == (2, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
        else:
            return None
        if dtype.hasobject:
            return None
        offset = f.tell()
    return np.memmap(path, dtype=dtype, mode="r", offset=offset, shape=shape, order="F" if fortran else "C")


def _read_npz(path):
    import zipfile

    keys = ("activations", "positions", "headings", "decoded_positions", "extent", "config")
    out = {}
    # The activations are the bulk of the file: map them (and any other uncompressed array) straight from
    # disk instead of copying them through zipfile.
    with zipfile.ZipFile(path) as zf:
        for info in zf.infolist():
            key = info.filename[:-4] if info.filename.endswith(".npy") else None
            if key in keys and key != "config":
                arr = _stored_member(path, info)
                if arr is not None:
                    out[key] = arr
    with np.load(path, allow_pickle=False) as z:
        for k in keys:
            if k in z.files and k not in out:
                out[k] = z[k]
    return out


def _read_npy(path):
    # A bare .npy holds only the activations; positions and headings come from siblings
    # <stem>.positions.npy and <stem>.headings.npy.
    out = {"activations": np.load(path, mmap_mode="r", allow_pickle=False)}
    stem = path.name[: -len(".npy")]
    for key in ("positions", "headings", "extent"):
        sib = path.with_name(f"{stem}.{key}.npy")
        if sib.exists():
            out[key] = np.load(sib, allow_pickle=False)
    return out


def _read_h5(path):
    import h5py

    out = {}
    with h5py.File(path, "r") as f:
        for key in ("activations", "positions", "headings", "decoded_positions", "extent"):
            if key in f:
                if not isinstance(f[key], h5py.Dataset):
                    raise GridstatsInputError(
                        f"{path}: expected '{key}' to be a dataset, got a {type(f[key]).__name__}"
                    )
                out[key] = f[key][()]
            elif key == "extent" and "extent" in f.attrs:
                out[key] = np.asarray(f.attrs["extent"])
        if "config" in f and isinstance(f["config"], h5py.Dataset):
            out["config"] = f["config"][()]
        elif "config" in f.attrs:
            out["config"] = f.attrs["config"]
    return out


def _column_to_numpy(col, name, path):
    import pyarrow as pa

    arr = col.combine_chunks() if hasattr(col, "combine_chunks") else col
    shape = [len(arr)]
    while pa.types.is_fixed_size_list(arr.type) or pa.types.is_list(arr.type) or pa.types.is_large_list(arr.type):
        if pa.types.is_fixed_size_list(arr.type):
            shape.append(arr.type.list_size)
        else:
            lengths = np.unique(arr.value_lengths().to_numpy(zero_copy_only=False))
            if lengths.size != 1:
                raise GridstatsInputError(f"{path}: expected column '{name}' with lists of one length, got {lengths}")
            shape.append(int(lengths[0]))
        arr = arr.flatten()
    if arr.null_count:
        raise GridstatsInputError(f"{path}: expected column '{name}' without nulls, got {arr.null_count}")
    return arr.to_numpy(zero_copy_only=False).reshape(shape)


def _read_parquet(path):
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    names = set(table.column_names)
    out = {k: _column_to_numpy(table[k], k, path) for k in (*KEYS, "decoded_positions") if k in names}
    if "positions" not in out and {"x", "y"} <= names:
        out["positions"] = np.stack(
            [_column_to_numpy(table["x"], "x", path), _column_to_numpy(table["y"], "y", path)], axis=-1
        )
    meta = table.schema.metadata or {}
    if b"extent" in meta:
        out["extent"] = np.asarray(json.loads(meta[b"extent"]))
    if b"config" in meta:
        out["config"] = meta[b"config"].decode()
    return out


def read_activations(path, *, extent=None):
    """Read an activations file.

    Parameters
    ----------
    path : str or Path
        ``.npz`` / HDF5 (``.h5``, ``.hdf5``) / Parquet with keys ``activations`` (T, U) or (N, steps, U),
        ``positions`` (..., 2) metres, optional ``headings`` (...) radians, optional ``extent`` (2, 2)
        metres ``[[xmin, xmax], [ymin, ymax]]`` and optional ``config`` (a JSON string). A ``.npy`` holds the
        activations alone, with ``<stem>.positions.npy`` (and ``<stem>.headings.npy``) beside it.
    extent : ((xmin, xmax), (ymin, ymax)), optional, keyword-only
        Overrides the file's extent.

    Returns
    -------
    data : dict
        ``activations`` (T, U), ``positions`` (T, 2), ``headings`` (T,) or None (samples flattened in
        order), ``decoded_positions`` (T, 2) or None (a network's position estimate, metres), ``extent``
        (or None: then the scorer uses the positions' min and max), ``config`` (dict or
        None) and ``path``.
    """
    path = Path(path)
    if not path.exists():
        raise GridstatsInputError(f"expected an activations file, got no file at {path}")
    suffix = path.suffix.lower()
    readers = {".npz": _read_npz, ".npy": _read_npy, ".h5": _read_h5, ".hdf5": _read_h5, ".parquet": _read_parquet}
    if suffix not in readers:
        raise GridstatsInputError(f"expected a file ending in {', '.join(SUFFIXES)}, got {path.name!r}")
    import zipfile

    try:
        raw = readers[suffix](path)
    except GridstatsInputError:
        raise
    # A damaged or foreign file surfaces as any of these, depending on the format and where it breaks
    # (a truncated .npz is a BadZipFile, an odd HDF5 object a TypeError): all are bad input, not bugs.
    except (OSError, ValueError, KeyError, TypeError, EOFError, zipfile.BadZipFile) as exc:
        raise GridstatsInputError(f"{path}: could not read it as {suffix} ({exc})") from None
    for key in ("activations", "positions"):
        if key not in raw:
            hint = f"; put the positions in {path.stem}.positions.npy" if suffix == ".npy" else ""
            raise GridstatsInputError(f"{path}: expected key '{key}', got keys {sorted(raw)}{hint}")
    act = np.asarray(raw["activations"])
    pos = np.asarray(raw["positions"])
    if act.dtype.kind not in "fiu" or pos.dtype.kind not in "fiu":
        raise GridstatsInputError(f"{path}: expected numeric activations and positions, got {act.dtype}, {pos.dtype}")
    if act.ndim not in (2, 3):
        raise GridstatsInputError(f"{path}: expected 'activations' of shape (T, U) or (N, steps, U), got {act.shape}")
    if act.size == 0:
        raise GridstatsInputError(
            f"{path}: expected 'activations' with at least one sample and one unit, got shape {act.shape}"
        )
    lead = act.shape[:-1]
    if pos.shape != lead + (2,):
        raise GridstatsInputError(
            f"{path}: expected 'positions' of shape {lead + (2,)} to match 'activations' {act.shape}, got {pos.shape}"
        )
    hd = raw.get("headings")
    if hd is not None:
        hd = np.asarray(hd)
        if hd.shape != lead:
            raise GridstatsInputError(
                f"{path}: expected 'headings' of shape {lead} to match 'activations' {act.shape}, got {hd.shape}"
            )
        hd = hd.reshape(-1)
    decoded = raw.get("decoded_positions")
    if decoded is not None:
        decoded = np.asarray(decoded)
        if decoded.shape != pos.shape:
            raise GridstatsInputError(
                f"{path}: expected 'decoded_positions' of shape {pos.shape} like 'positions', got {decoded.shape}"
            )
        decoded = decoded.reshape(-1, 2)
    # Reported here by name; the scorer then drops those samples. (Non-finite activations are counted by
    # the binning pass itself, which saves a scan of the largest array.)
    for key, arr in (("positions", pos), ("headings", hd)):
        if arr is not None and arr.dtype.kind == "f" and arr.size and not np.isfinite(arr).all():
            warn(f"{path}: '{key}' holds {int((~np.isfinite(arr)).sum())} non-finite values")
    if extent is not None:
        ext = check_extent(extent)  # the caller's extent: its error is not about the file
    elif raw.get("extent") is not None:
        try:
            ext = check_extent(np.asarray(raw["extent"], dtype=np.float64))
        except (GridstatsInputError, ValueError, TypeError) as exc:
            raise GridstatsInputError(f"{path}: 'extent': {exc}") from None
    else:
        ext = None
    return {
        "activations": act.reshape(-1, act.shape[-1]),
        "positions": pos.reshape(-1, 2),
        "headings": hd,
        "decoded_positions": decoded,
        "extent": ext,
        "config": _parse_config(raw.get("config"), path),
        "path": str(path),
    }


def write_bytes(data: bytes, path) -> Path:
    """Write ``data`` to ``path`` through a temporary name in the same directory, then rename."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        tmp.write_bytes(data)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def write_table(table, path) -> Path:
    """Write a score table as Parquet (metadata kept) or CSV (by suffix), atomically.

    Parameters
    ----------
    table : pyarrow.Table
    path : str or Path
        Ending in ``.parquet`` or ``.csv``.
    """
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".parquet", ".csv"):
        raise GridstatsInputError(f"expected an output ending in .parquet or .csv, got {path.name!r}")
    if not path.parent.is_dir():
        raise GridstatsInputError(f"expected an existing directory for {path}, got none; create {path.parent} first")
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        if suffix == ".parquet":
            pq.write_table(table, tmp)
        else:
            pacsv.write_csv(table, tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path
