"""The readers of each activations file format (``.npz``, ``.npy``, HDF5, Parquet), and their guards.

Each reader returns the raw arrays it found under the documented keys (docs/gridstats.md, "Activations
files"), unchecked; :func:`gridstats.io.read_activations` checks them. The guards here refuse, before anything
is allocated or parsed, what would make a parser misbehave on a damaged file: a pickled object array, an
.npy header declaring more bytes than there are, an HDF5 dataset storing fewer bytes than its shape, a global
heap that HDF5 would walk forever.
"""

from __future__ import annotations

import json
import os
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from ._files import check_input_file
from ._validation import GridstatsInputError

__all__ = ["KEYS", "SUFFIXES", "FORMAT", "READERS", "read_error", "could_not_read", "check_numbers"]

KEYS = ("activations", "positions", "headings")
SUFFIXES = (".npy", ".npz", ".h5", ".hdf5", ".parquet")
_ARRAY_KEYS = ("activations", "positions", "headings", "decoded_positions", "extent")
# Constant keys stored as JSON text (docs/activations.md): kept as stored, parsed by read_activations.
_TEXT_KEYS = ("config", "geometry")
FORMAT = {".npz": "an .npz archive", ".npy": "an .npy array", ".h5": "an HDF5 file", ".hdf5": "an HDF5 file",
          ".parquet": "a Parquet file"}  # fmt: skip
_NPY_MAGIC = b"\x93NUMPY"

# What a reader found: the raw arrays under the documented keys, and 'config' and 'geometry' as stored (unchecked).
Raw = dict[str, Any]


def read_error(exc: BaseException) -> bool:
    """Whether ``exc``, raised while parsing a file, means the file is damaged or foreign (not a bug here)."""
    import struct
    import tokenize
    import zlib

    # Each parser fails its own way depending on where a file breaks: zipfile (BadZipFile, zlib.error,
    # NotImplementedError for a flipped compression method), numpy's header parser (SyntaxError,
    # tokenize.TokenError), h5py (RuntimeError, OSError, KeyError) and pyarrow (its own classes).
    known = (OSError, ValueError, KeyError, TypeError, EOFError, IndexError, OverflowError, RuntimeError,
             NotImplementedError, SyntaxError, tokenize.TokenError, zlib.error, struct.error,
             zipfile.BadZipFile, zipfile.LargeZipFile)  # fmt: skip
    return isinstance(exc, known) or type(exc).__module__.split(".")[0] in ("pyarrow", "h5py")


def _npy_header(f: IO[bytes], where: str, available: int) -> tuple[tuple[int, ...], bool, np.dtype[Any], int]:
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


def _wanted(name: str | None, key: str) -> str | None:
    """The raw key under which to keep the file's array ``name`` when ``key`` is scored, or None to skip it."""
    if name == key:
        return "activations"
    if name == "activations" or name not in (*_ARRAY_KEYS, *_TEXT_KEYS):
        return None
    return name


def _read_npz(path: Path, key: str = "activations") -> tuple[Raw, list[str]]:
    out = {}
    found = []
    with zipfile.ZipFile(path) as zf:
        for info in zf.infolist():
            name = info.filename[:-4] if info.filename.endswith(".npy") else None
            if name is not None:
                found.append(name)
            wanted = _wanted(name, key)
            if wanted is None:
                continue
            key_of_member = wanted
            where = f"{path}: member {info.filename}"
            with zf.open(info) as member:
                shape, fortran, dtype, header = _npy_header(member, where, info.file_size)
            if info.compress_type == zipfile.ZIP_STORED and key_of_member not in _TEXT_KEYS:
                # The activations are the bulk of the file: map them (and any other uncompressed array)
                # straight from disk instead of copying them through zipfile. (This skips the zip CRC:
                # the price of not reading gigabytes twice.)
                out[key_of_member] = _mapped_member(path, info, shape, fortran, dtype, header)
            else:
                with zf.open(info) as member:  # reading it whole checks the zip CRC
                    out[key_of_member] = np.lib.format.read_array(member, allow_pickle=False)
    return out, found


def _mapped_member(path: Path, info: zipfile.ZipInfo, shape: tuple[int, ...], fortran: bool, dtype: np.dtype[Any],
                   header: int) -> NDArray[Any]:  # fmt: skip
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


def _load_npy(path: Path, *, mmap: bool) -> NDArray[Any]:
    size = path.stat().st_size
    with open(path, "rb") as f:
        shape, fortran, dtype, header = _npy_header(f, str(path), size)
    if mmap and 0 not in shape:
        return np.memmap(path, dtype=dtype, mode="r", offset=header, shape=shape, order="F" if fortran else "C")
    return np.load(path, allow_pickle=False)


def _read_npy(path: Path, key: str = "activations") -> tuple[Raw, list[str]]:
    # A bare .npy holds only the activations; positions and headings come from siblings
    # <stem>.positions.npy and <stem>.headings.npy.
    if key != "activations":
        raise GridstatsInputError(f"{path}: expected a file with several keys for key {key!r}, got an .npy array, "
                                  "which holds the activations alone; score an .npz, .h5 or .parquet file")  # fmt: skip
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
                if not read_error(exc):
                    raise
                raise GridstatsInputError(could_not_read(sib, ".npy", exc)) from None
    return out, [k for k in out if k != "extent"]


_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
_GCOL = b"GCOL\x01\x00\x00\x00"  # a global heap collection, version 1 (the only one HDF5 writes)


def _check_global_heaps(path: Path, ds: Any = None) -> None:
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


def _read_h5(path: Path, key: str = "activations") -> tuple[Raw, list[str]]:
    import h5py

    out = {}
    with h5py.File(path, "r") as f:
        found = list(f.keys())
        for name in (key, *_ARRAY_KEYS, *_TEXT_KEYS):
            stored = _wanted(name, key)
            if stored is None or stored in out:
                continue
            if name in f:
                ds = f[name]
                if not isinstance(ds, h5py.Dataset):
                    raise GridstatsInputError(f"{path}: expected '{name}' to be a dataset, got a {type(ds).__name__}")
                if name not in _TEXT_KEYS:
                    # Before reading: a variable-length array would be read through the global heap, and a
                    # huge string array for nothing.
                    check_numbers(ds, name, path)
                # A flipped dimension in the metadata would make h5py allocate (and zero-fill) a huge array:
                # an unfiltered dataset must store all the bytes its shape declares.
                dcpl = ds.id.get_create_plist()
                plain = dcpl.get_nfilters() == 0 and dcpl.get_external_count() == 0
                if plain and ds.id.get_storage_size() < ds.nbytes:
                    raise GridstatsInputError(
                        f"{path}: expected '{name}' to store {ds.nbytes} bytes for shape {ds.shape} {ds.dtype}, "
                        f"got {ds.id.get_storage_size()}; the file is damaged or was not fully written: write it again"
                    )
                if name in _TEXT_KEYS and ds.dtype.kind == "O":
                    _check_global_heaps(path, ds)
                out[stored] = ds[()]
            elif name in ("extent", *_TEXT_KEYS) and name in f.attrs:
                dtype = f.attrs.get_id(name).dtype
                if name == "extent":
                    check_numbers(np.empty(0, dtype), "extent", path)
                elif dtype.kind == "O":
                    _check_global_heaps(path)
                out[name] = f.attrs[name]
    return out, found


def _column_to_numpy(col: Any, name: str, path: Path) -> NDArray[Any]:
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


def _read_parquet(path: Path, key: str = "activations") -> tuple[Raw, list[str]]:
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    names = set(table.column_names)
    out = {k: _column_to_numpy(table[k], k, path) for k in (*KEYS[1:], "decoded_positions") if k in names}
    if key in names:
        out = {"activations": _column_to_numpy(table[key], key, path), **out}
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
    for name in _TEXT_KEYS:
        if name.encode() in meta:
            out[name] = meta[name.encode()]
    return out, list(table.column_names)


def could_not_read(path: Path, suffix: str, exc: BaseException) -> str:
    detail = " ".join(str(exc).split()) or type(exc).__name__  # h5py's messages span lines
    return (f"{path}: could not read it as {suffix} ({detail[:300]}); expected {FORMAT[suffix]}: the file is "
            "damaged, cut short or of another format; write it again")  # fmt: skip


def check_numbers(arr: NDArray[Any], key: str, path: Path) -> None:
    kind = arr.dtype.kind
    if kind in "fiu":
        return
    hint = {"c": "; store the real part (or the magnitude) as floats", "b": "; store them as 0.0 and 1.0",
            "O": "; store a numeric array, not Python objects", "U": "; store numbers, not text",
            "S": "; store numbers, not text"}.get(kind, "")  # fmt: skip
    raise GridstatsInputError(f"{path}: expected '{key}' to hold real numbers, got dtype {arr.dtype}{hint}")


# Reader of each suffix: (path, key) -> the raw arrays (and 'config') it found, the array under ``key`` as
# 'activations'; and the names of the arrays in the file.
READERS: dict[str, Callable[[Path, str], tuple[Raw, list[str]]]] = {".npz": _read_npz, ".npy": _read_npy, ".h5": _read_h5, ".hdf5": _read_h5, ".parquet": _read_parquet}
