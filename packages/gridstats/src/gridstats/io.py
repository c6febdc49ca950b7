"""Activations files in (``.npy``, ``.npz``, HDF5, Parquet) and score tables out (Parquet, CSV).

The keys are documented in docs/gridstats.md, section "Activations files". Every way a file can be
unusable (missing, a directory, empty, cut short, damaged, of the wrong dtype or shape) is a
:class:`GridstatsInputError` naming the file; every output is written atomically (:mod:`gridstats._atomic`).
"""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import numpy as np

from ._atomic import atomic_write, write_bytes
from ._validation import GridstatsInputError, check_extent, warn

__all__ = ["read_activations", "write_table", "write_bytes", "check_input_file", "KEYS"]

KEYS = ("activations", "positions", "headings")
SUFFIXES = (".npy", ".npz", ".h5", ".hdf5", ".parquet")
_ARRAY_KEYS = ("activations", "positions", "headings", "decoded_positions", "extent")
_FORMAT = {".npz": "an .npz archive", ".npy": "an .npy array", ".h5": "an HDF5 file", ".hdf5": "an HDF5 file",
           ".parquet": "a Parquet file"}  # fmt: skip
_NPY_MAGIC = b"\x93NUMPY"


def _what_is_there(path: Path) -> str | None:
    """None for a regular file, else what the path is ("no file", "a directory", ...), for the message."""
    try:
        st = os.stat(path)
    except (FileNotFoundError, NotADirectoryError):
        return "a broken symbolic link" if os.path.islink(path) else "no file"
    except OSError as exc:
        return f"a path it cannot look at ({exc.strerror})"
    mode = st.st_mode
    if stat.S_ISREG(mode):
        return None
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a named pipe"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):  # fmt: skip
        if test(mode):
            return name
    return "something that is not a regular file"


def check_input_file(path, what: str) -> Path:
    """Refuse, by what is there instead, a path that is not a non-empty readable regular file.

    Parameters
    ----------
    path : str or Path
    what : str
        What the file should be, for the message ("an activations file").

    Returns
    -------
    path : Path

    Raises
    ------
    GridstatsInputError
        "expected <what>, got a directory at <path>" (or no file, a named pipe, an empty file, ...).
    """
    path = Path(path)
    there = _what_is_there(path)
    if there == "no file":
        raise GridstatsInputError(f"expected {what}, got no file at {path}")
    if there is not None:
        # A pipe or a device would block or stream forever; a directory is a likely slip of the tab key.
        raise GridstatsInputError(f"expected {what}, got {there} at {path}; name a regular file")
    if path.stat().st_size == 0:
        raise GridstatsInputError(
            f"expected {what}, got an empty file (0 bytes) at {path} (probably cut short while being written): "
            "write it again"
        )
    try:
        with open(path, "rb"):
            pass
    except OSError as exc:
        raise GridstatsInputError(f"expected {what} that can be read, got {exc.strerror} at {path}") from None
    return path


def _read_error(exc) -> bool:
    """Whether ``exc``, raised while parsing a file, means the file is damaged or foreign (not a bug here)."""
    import struct
    import tokenize
    import zipfile
    import zlib

    # Each parser fails its own way depending on where a file breaks: zipfile (BadZipFile, zlib.error,
    # NotImplementedError for a flipped compression method), numpy's header parser (SyntaxError,
    # tokenize.TokenError), h5py (RuntimeError, OSError, KeyError) and pyarrow (its own classes).
    known = (OSError, ValueError, KeyError, TypeError, EOFError, IndexError, OverflowError, RuntimeError,
             NotImplementedError, SyntaxError, tokenize.TokenError, zlib.error, struct.error,
             zipfile.BadZipFile, zipfile.LargeZipFile)  # fmt: skip
    return isinstance(exc, known) or type(exc).__module__.split(".")[0] in ("pyarrow", "h5py")


def _npy_header(f, where: str, available: int):
    """Parse the header of an .npy stream at its start and check it against the bytes there.

    Returns ``(shape, fortran, dtype, header_length)``. Refuses a foreign or damaged header, a pickled
    object array (``allow_pickle`` stays off: unpickling runs code from the file), and a header whose
    declared array is larger or smaller than the ``available`` bytes (a cut or flipped file), before
    anything is allocated from it.
    """
    start = f.tell()
    magic = f.read(len(_NPY_MAGIC))
    if magic != _NPY_MAGIC:
        raise GridstatsInputError(
            f"{where}: expected an .npy array (starting {_NPY_MAGIC!r}), got {magic!r}; "
            "the file is damaged or was not written by numpy: write it again"
        )
    f.seek(start)
    version = np.lib.format.read_magic(f)
    if version == (1, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
    elif version == (2, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
    elif version == (3, 0) and hasattr(np.lib.format, "_read_array_header"):
        shape, fortran, dtype = np.lib.format._read_array_header(f, version)
    else:
        raise GridstatsInputError(f"{where}: expected .npy format version 1, 2 or 3, got {version}")
    if dtype.hasobject:
        raise GridstatsInputError(
            f"{where}: expected a plain numeric or string array, got a pickled Python object array (dtype "
            f"{dtype}), which gridstats never loads (unpickling can run code); save it with a numeric dtype"
        )
    header = f.tell() - start
    declared = int(np.prod(shape, dtype=object)) * dtype.itemsize
    if header + declared != available:
        raise GridstatsInputError(
            f"{where}: expected {declared} bytes of data for shape {shape} {dtype}, got {available - header}; "
            "the file was cut short or damaged: write it again"
        )
    return shape, fortran, dtype, header


def _read_npz(path):
    import zipfile

    out = {}
    with zipfile.ZipFile(path) as zf:
        for info in zf.infolist():
            key = info.filename[:-4] if info.filename.endswith(".npy") else None
            if key not in (*_ARRAY_KEYS, "config"):
                continue
            where = f"{path}: member {info.filename}"
            with zf.open(info) as member:
                shape, fortran, dtype, header = _npy_header(member, where, info.file_size)
            if info.compress_type == zipfile.ZIP_STORED and key != "config":
                # The activations are the bulk of the file: map them (and any other uncompressed array)
                # straight from disk instead of copying them through zipfile. (This skips the zip CRC:
                # the price of not reading gigabytes twice.)
                out[key] = _mapped_member(path, info, shape, fortran, dtype, header)
            else:
                with zf.open(info) as member:  # reading it whole checks the zip CRC
                    out[key] = np.lib.format.read_array(member, allow_pickle=False)
    return out


def _mapped_member(path, info, shape, fortran, dtype, header):
    import struct

    with open(path, "rb") as f:
        f.seek(info.header_offset)
        head = f.read(30)
    if len(head) < 30 or head[:4] != b"PK\x03\x04":
        raise GridstatsInputError(f"{path}: expected a zip entry for {info.filename}, got damaged bytes")
    name_len, extra_len = struct.unpack("<HH", head[26:30])
    offset = info.header_offset + 30 + name_len + extra_len + header
    if offset + info.file_size - header > path.stat().st_size:
        raise GridstatsInputError(f"{path}: expected {info.filename} within the file, got it cut short")
    if 0 in shape:
        return np.zeros(shape, dtype=dtype)  # np.memmap refuses an empty map
    return np.memmap(path, dtype=dtype, mode="r", offset=offset, shape=shape, order="F" if fortran else "C")


def _load_npy(path, *, mmap):
    size = path.stat().st_size
    with open(path, "rb") as f:
        shape, fortran, dtype, header = _npy_header(f, str(path), size)
    if mmap and 0 not in shape:
        return np.memmap(path, dtype=dtype, mode="r", offset=header, shape=shape, order="F" if fortran else "C")
    return np.load(path, allow_pickle=False)


def _read_npy(path):
    # A bare .npy holds only the activations; positions and headings come from siblings
    # <stem>.positions.npy and <stem>.headings.npy.
    out = {"activations": _load_npy(path, mmap=True)}
    stem = path.name[: -len(".npy")]
    for key in ("positions", "headings", "extent"):
        sib = path.with_name(f"{stem}.{key}.npy")
        if os.path.lexists(sib):
            check_input_file(sib, f"the {key} of {path} as an .npy array")
            try:
                out[key] = _load_npy(sib, mmap=False)
            except GridstatsInputError:
                raise
            except Exception as exc:
                if not _read_error(exc):
                    raise
                raise GridstatsInputError(_could_not_read(sib, ".npy", exc)) from None
    return out


_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
_GCOL = b"GCOL\x01\x00\x00\x00"  # a global heap collection, version 1 (the only one HDF5 writes)


def _check_global_heaps(path, ds=None):
    """Refuse a damaged global heap before HDF5 parses it.

    Variable-length strings (the 'config' dataset or attribute) live in global heap collections. HDF5 2.0
    walks a collection object by object, each step the object's declared size: a size flipped to zero
    makes it loop forever (found by flipping one bit of a config string's heap), so the walk is replayed
    here first. For a contiguous dataset ``ds`` the collection is the one its heap ID points to; otherwise
    (an attribute) every collection in the file, found by its 8-byte signature: data that merely contains
    those bytes would also have to look like a whole collection to be refused, which numbers do not.
    """
    import mmap

    with open(path, "rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as m:
        base = next((b for b in (0, *(512 << k for k in range(24))) if m[b : b + 8] == _HDF5_SIGNATURE), None)
        if base is None or len(m) < base + 16:
            raise GridstatsInputError(f"{path}: expected an HDF5 signature {_HDF5_SIGNATURE!r}, got none")
        # Sizes of offsets and lengths: bytes 13, 14 of a version 0/1 superblock, bytes 9, 10 of a 2/3 one.
        o, n = (m[base + 13], m[base + 14]) if m[base + 8] in (0, 1) else (m[base + 9], m[base + 10])
        if o not in (2, 4, 8, 16) or n not in (2, 4, 8, 16):
            raise GridstatsInputError(f"{path}: expected HDF5 sizes of offsets and lengths of 2 to 16 bytes, got {o}, {n}")
        offset = ds.id.get_offset() if ds is not None else None
        if offset is not None and ds.shape == () and offset + 8 + o <= len(m):
            # A scalar string's storage: its length (4 bytes), the collection's address, the object's index.
            at = base + int.from_bytes(m[offset + 4 : offset + 4 + o], "little")
            if m[at : at + 8] != _GCOL:
                raise GridstatsInputError(f"{path}: expected a global heap at byte {at} for '{ds.name}', got none; "
                                          "the file is damaged: write it again")  # fmt: skip
            heaps = [at]
        else:
            heaps = []
            at = m.find(_GCOL)
            while at >= 0:
                heaps.append(at)
                at = m.find(_GCOL, at + 8)
        objhdr = 8 + n
        for at in heaps:
            size = int.from_bytes(m[at + 8 : at + 8 + n], "little")
            end = at + size
            p = at + 8 + n
            if size < 8 + n or end > len(m):
                raise GridstatsInputError(f"{path}: expected a global heap of at most {len(m) - at} bytes at {at}, "
                                          f"got {size}; the file is damaged or cut short: write it again")  # fmt: skip
            while p + objhdr <= end:  # as H5HG__cache_heap_deserialize: a tail too small for a header is free space
                idx = int.from_bytes(m[p : p + 2], "little")
                osize = int.from_bytes(m[p + 8 : p + 8 + n], "little")
                need = objhdr + -(-osize // 8) * 8 if idx else osize
                if need == 0 or p + need > end:
                    raise GridstatsInputError(
                        f"{path}: expected the global heap at byte {at} to hold whole objects, got object {idx} of "
                        f"{osize} bytes at byte {p}; the file is damaged: write it again"
                    )
                p += need


def _read_h5(path):
    import h5py

    out = {}
    with h5py.File(path, "r") as f:
        for key in (*_ARRAY_KEYS, "config"):
            if key in f:
                ds = f[key]
                if not isinstance(ds, h5py.Dataset):
                    raise GridstatsInputError(f"{path}: expected '{key}' to be a dataset, got a {type(ds).__name__}")
                if key != "config":
                    # Before reading: a variable-length array would be read through the global heap, and a
                    # huge string array for nothing.
                    _check_numbers(ds, key, path)
                # A flipped dimension in the metadata would make h5py allocate (and zero-fill) a huge array:
                # an unfiltered dataset must store all the bytes its shape declares.
                dcpl = ds.id.get_create_plist()
                plain = dcpl.get_nfilters() == 0 and dcpl.get_external_count() == 0
                if plain and ds.id.get_storage_size() < ds.nbytes:
                    raise GridstatsInputError(
                        f"{path}: expected '{key}' to store {ds.nbytes} bytes for shape {ds.shape} {ds.dtype}, "
                        f"got {ds.id.get_storage_size()}; the file is damaged or was not fully written: write it again"
                    )
                if key == "config" and ds.dtype.kind == "O":
                    _check_global_heaps(path, ds)
                out[key] = ds[()]
            elif key in ("extent", "config") and key in f.attrs:
                dtype = f.attrs.get_id(key).dtype
                if key == "extent":
                    _check_numbers(np.empty(0, dtype), "extent", path)
                elif dtype.kind == "O":
                    _check_global_heaps(path)
                out[key] = f.attrs[key]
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
    if not (pa.types.is_integer(arr.type) or pa.types.is_floating(arr.type)):
        raise GridstatsInputError(f"{path}: expected column '{name}' of numbers, got type {arr.type}")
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
        try:
            out["extent"] = np.asarray(json.loads(meta[b"extent"]))
        except ValueError:
            raise GridstatsInputError(
                f"{path}: expected the 'extent' metadata as JSON [[xmin, xmax], [ymin, ymax]], "
                f"got {meta[b'extent'][:60]!r}"
            ) from None
    if b"config" in meta:
        out["config"] = meta[b"config"]
    return out


def _could_not_read(path, suffix, exc) -> str:
    detail = " ".join(str(exc).split()) or type(exc).__name__  # h5py's messages span lines
    return (f"{path}: could not read it as {suffix} ({detail[:300]}); expected {_FORMAT[suffix]}: the file is "
            "damaged, cut short or of another format; write it again")  # fmt: skip


def _decode(v):
    if isinstance(v, np.ndarray) and v.shape == () and v.dtype.kind in "SUO":
        v = v.item()
    if isinstance(v, (bytes, np.bytes_)):
        return bytes(v).decode()
    return v


def _parse_config(v, path):
    if v is None:
        return None
    try:
        v = _decode(v)
        parsed = v if isinstance(v, dict) else json.loads(v) if isinstance(v, str) else None
    except ValueError:  # UnicodeDecodeError and JSONDecodeError alike
        parsed = None
    if not isinstance(parsed, dict):
        shown = bytes(v)[:60] if isinstance(v, bytes) else v[:60] if isinstance(v, str) else " ".join(str(v).split())[:60]
        raise GridstatsInputError(
            f"{path}: expected 'config' to be a JSON object in a string, got {shown!r}; "
            "store json.dumps(config) or leave it out"
        )
    return parsed


def _check_numbers(arr, key, path):
    kind = arr.dtype.kind
    if kind in "fiu":
        return
    hint = {"c": "; store the real part (or the magnitude) as floats", "b": "; store them as 0.0 and 1.0",
            "O": "; store a numeric array, not Python objects", "U": "; store numbers, not text",
            "S": "; store numbers, not text"}.get(kind, "")  # fmt: skip
    raise GridstatsInputError(f"{path}: expected '{key}' to hold real numbers, got dtype {arr.dtype}{hint}")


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

    Raises
    ------
    GridstatsInputError
        For every file that cannot be used, naming it: missing, not a regular file, empty, damaged or cut
        short, a foreign format, a pickled object array, keys missing or of the wrong dtype or shape, an
        invalid extent or config, or no finite position at all. Every check runs before any warning.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    readers = {".npz": _read_npz, ".npy": _read_npy, ".h5": _read_h5, ".hdf5": _read_h5, ".parquet": _read_parquet}
    check_input_file(path, f"an activations file ({_FORMAT[suffix]})" if suffix in readers else "an activations file")
    if suffix not in readers:
        raise GridstatsInputError(f"expected a file ending in {', '.join(SUFFIXES)}, got {path.name!r}")
    try:
        raw = readers[suffix](path)
    except GridstatsInputError:
        raise
    except Exception as exc:
        if not _read_error(exc):
            raise
        raise GridstatsInputError(_could_not_read(path, suffix, exc)) from None
    for key in ("activations", "positions"):
        if key not in raw:
            hint = f"; put the positions in {path.stem}.positions.npy" if suffix == ".npy" else ""
            raise GridstatsInputError(f"{path}: expected key '{key}', got keys {sorted(raw)}{hint}")
    arrays = {k: np.asarray(raw[k]) for k in ("activations", "positions", "headings", "decoded_positions")
              if raw.get(k) is not None}  # fmt: skip
    for key, arr in arrays.items():
        _check_numbers(arr, key, path)
    act, pos = arrays["activations"], arrays["positions"]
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
    hd = arrays.get("headings")
    if hd is not None:
        if hd.shape != lead:
            raise GridstatsInputError(
                f"{path}: expected 'headings' of shape {lead} to match 'activations' {act.shape}, got {hd.shape}"
            )
        hd = hd.reshape(-1)
    decoded = arrays.get("decoded_positions")
    if decoded is not None:
        if decoded.shape != pos.shape:
            raise GridstatsInputError(
                f"{path}: expected 'decoded_positions' of shape {pos.shape} like 'positions', got {decoded.shape}"
            )
        decoded = decoded.reshape(-1, 2)
    if extent is not None:
        ext = check_extent(extent)  # the caller's extent: its error is not about the file
    elif raw.get("extent") is not None:
        stored = np.asarray(raw["extent"])
        if stored.dtype.kind not in "fiu":
            raise GridstatsInputError(
                f"{path}: expected 'extent' as numbers [[xmin, xmax], [ymin, ymax]] in metres, got dtype {stored.dtype}"
            )
        try:
            ext = check_extent(stored.astype(np.float64))
        except GridstatsInputError as exc:
            raise GridstatsInputError(f"{path}: 'extent': {exc}") from None
    else:
        ext = None
    config = _parse_config(raw.get("config"), path)
    finite = {}
    for key, arr in (("positions", pos), ("headings", hd)):
        if arr is not None and arr.dtype.kind == "f" and arr.size:
            finite[key] = int(np.isfinite(arr).sum())
    if finite.get("positions", 1) == 0:
        raise GridstatsInputError(
            f"{path}: expected finite 'positions', got all {pos.size} values NaN or infinite; nothing can be binned"
        )
    # Reported here by name; the scorer then drops those samples. (Non-finite activations are counted by
    # the binning pass itself, which saves a scan of the largest array.)
    for key, arr in (("positions", pos), ("headings", hd)):
        if key in finite and finite[key] < arr.size:
            warn(f"{path}: '{key}' holds {arr.size - finite[key]} non-finite values")
    return {
        "activations": act.reshape(-1, act.shape[-1]),
        "positions": pos.reshape(-1, 2),
        "headings": hd,
        "decoded_positions": decoded,
        "extent": ext,
        "config": config,
        "path": str(path),
    }


def write_table(table, path) -> Path:
    """Write a score table as Parquet (metadata kept) or CSV (by suffix), atomically.

    Parameters
    ----------
    table : pyarrow.Table
    path : str or Path
        Ending in ``.parquet`` or ``.csv``, in an existing directory. An earlier file of that name is
        replaced only once the new one is complete.

    Raises
    ------
    GridstatsInputError
        A wrong suffix or a missing directory.
    GridstatsOutputError
        The write failed (a full disk, an unwritable folder); the earlier file, if any, is untouched.
    """
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".parquet", ".csv"):
        raise GridstatsInputError(f"expected an output ending in .parquet or .csv, got {path.name!r}")
    check_output_folder(path.parent, f"an existing directory for {path}")
    # A score table is one row per unit (kilobytes to a few MB): built in memory, the bytes then go through
    # the one atomic writer, whose errors name the path and the free space.
    buf = pa.BufferOutputStream()
    if suffix == ".parquet":
        pq.write_table(table, buf)
    else:
        pacsv.write_csv(table, buf)
    with atomic_write(path) as f:
        f.write(memoryview(buf.getvalue()))
    return path


def blocking_parent(path):
    """The nearest existing parent of ``path`` when it is not a directory: ``(parent, what it is)``, else None."""
    for parent in Path(path).parents:
        there = _what_is_there(parent)
        if there == "a directory":
            return None
        if there != "no file":
            return parent, there or "a file"
    return None


def check_output_folder(folder, what: str) -> Path:
    """Refuse, by what is there instead, an output folder that is not an existing directory.

    Parameters
    ----------
    folder : str or Path
    what : str
        For the message ("an existing directory for scores.parquet").

    Raises
    ------
    GridstatsInputError
        "expected <what>, got no directory at <folder>; create it first" (or a file, a named pipe, ...).
    """
    folder = Path(folder)
    there = _what_is_there(folder)
    if there == "a directory":
        return folder
    if there is None:
        there = "a file"
    if there == "no file":
        blocked = blocking_parent(folder)
        if blocked is not None:  # "create it first" would not help: name what stands in the way
            raise GridstatsInputError(
                f"expected {what}, got {blocked[1]} at {blocked[0]}, where a directory should be; choose another place"
            )
        raise GridstatsInputError(f"expected {what}, got none at {folder}; create {folder} first")
    raise GridstatsInputError(f"expected {what}, got {there} at {folder}; choose another place")
