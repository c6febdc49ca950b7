"""Streaming writers of activation files (``.h5``, ``.npz``, ``.parquet``) in the layout of docs/activations.md.

A writer is created with the per-trajectory shape of every array key and the total number of trajectories, takes
blocks of trajectories in order with :meth:`write`, and only on :meth:`close` flushes its temporary file to disk
and renames it to the final name, so an interrupted export never leaves a file that looks complete, and an
earlier file of that name stays whole until the new one replaces it.

Full disks. The uncompressed formats (``.h5``, ``.npz``) check before they start that the filesystem has room
for the whole file. This matters for HDF5: once the HDF5 library has failed a write for lack of space, the process
crashes (a segmentation fault) at the next flush or close, and nothing can be done about it from Python. So the
HDF5 writer also reserves the file's whole size on disk before its first block (``posix_fallocate``; glibc
emulates it on filesystems without native support), which closes the window between the check and the writes:
another process filling the disk meanwhile makes the reservation fail, cleanly. Every full-disk error is a
:class:`~slgcm.errors.StorageError`.
"""

from __future__ import annotations

import contextlib
import json
import os
import zipfile
from pathlib import Path

import numpy as np

from slgcm.atomic import FULL, check_free_space, commit, remove, storage_error, sweep_stale_temps, temp_name
from slgcm.errors import ConfigError, StorageError

__all__ = ["ActivationWriter", "open_writer", "FORMATS", "expected_bytes", "abort_open_writers"]

FORMATS = (".h5", ".npz", ".parquet")
_OPEN: set = set()  # writers not yet closed or aborted, for abort_open_writers


def abort_open_writers(out: str | Path | None = None) -> int:
    """Abort every writer of this process (of ``out`` only, when given) that is neither closed nor aborted; return
    how many.

    The command-line tools call this on their way out, so that a signal landing where no ``with`` block holds the
    writer yet (between its construction and the caller's ``with``) still leaves no temporary behind.
    """
    writers = [w for w in _OPEN if out is None or w.out == Path(out)]
    for w in writers:
        w.abort()
    return len(writers)
def _disk_full(exc: BaseException) -> bool:
    if isinstance(exc, OSError) and exc.errno in FULL:
        return True
    return "errno = 28" in str(exc) or "No space left on device" in str(exc)


def expected_bytes(n: int, shapes: dict[str, tuple[int, ...]]) -> int:
    """Bytes of the arrays of an export of ``n`` trajectories, uncompressed (float32, and int64 ``traj_id``)."""
    return sum(n * int(np.prod(shape, dtype=np.int64)) * (8 if key == "traj_id" else 4)
               for key, shape in shapes.items())


class ActivationWriter:
    """Base class: per-trajectory arrays ``arrays`` (shape (N, ...)) plus constant ``meta`` arrays and strings."""

    #: free space needed, as a multiple of the uncompressed size (0: no check; compressed formats)
    room_factor = 0.0

    def __init__(self, out: Path, n: int, shapes: dict[str, tuple[int, ...]], meta: dict):
        self.out, self.n, self.shapes, self.meta = Path(out), int(n), shapes, meta
        self.tmp = temp_name(self.out)
        self.done = 0
        _OPEN.add(self)
        sweep_stale_temps(self.out)  # left by a killed export of the same name
        if self.room_factor:
            check_free_space(self.out, self.room_factor * expected_bytes(self.n, shapes) + 2**20)

    def _write(self, block: dict[str, np.ndarray], start: int, k: int) -> None:
        """Write ``k`` trajectories of ``block`` at rows ``start:start + k`` (each format's own)."""
        raise NotImplementedError

    def _close(self) -> None:
        """Finish the temporary file (each format's own)."""
        raise NotImplementedError

    def write(self, block: dict[str, np.ndarray]) -> None:
        k = len(next(iter(block.values())))
        if self.done + k > self.n:
            raise ValueError(f"expected at most {self.n} trajectories, got {self.done + k}")
        with self._storage():
            self._write(block, self.done, k)
        self.done += k

    def close(self) -> Path:
        if self.done != self.n:
            raise ValueError(f"expected {self.n} trajectories written, got {self.done}")
        with self._storage():
            self._close()
            commit(self.tmp, self.out)
        _OPEN.discard(self)
        return self.out

    @property
    def closed(self) -> bool:
        """Whether the file is complete under its final name, or abandoned (its temporaries removed)."""
        return self not in _OPEN

    def abort(self) -> None:
        if self.closed:  # complete under its final name, or aborted already: nothing to undo
            return
        _OPEN.discard(self)
        try:
            self._close()
        except (OSError, RuntimeError, AttributeError):  # AttributeError: interrupted in the constructor
            pass  # the error that made us abort is the one to report
        finally:
            self._remove_temps()

    def _remove_temps(self) -> None:
        remove(self.tmp)

    @contextlib.contextmanager
    def _storage(self):
        """Turn a full disk into a StorageError, the temporaries removed (h5py reports it as a RuntimeError)."""
        try:
            yield
        except (OSError, RuntimeError) as exc:
            if not _disk_full(exc):
                raise
            _OPEN.discard(self)
            self._remove_temps()
            raise storage_error(self.out) from None

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            self.abort()


class _H5Writer(ActivationWriter):
    room_factor = 1.02

    def __init__(self, *args):
        super().__init__(*args)
        import h5py

        self.f = h5py.File(self.tmp, "w")
        for key, shape in self.shapes.items():
            self.f.create_dataset(key, shape=(self.n, *shape), dtype=np.float32 if key != "traj_id" else np.int64,
                                  chunks=(max(1, min(self.n, 256)), *shape))
        for key, value in self.meta.items():
            if isinstance(value, str):
                self.f.create_dataset(key, data=value, dtype=h5py.string_dtype())
            else:
                self.f.create_dataset(key, data=np.asarray(value))
        self._reserve(int(self.room_factor * expected_bytes(self.n, self.shapes)) + 2**20)

    def _reserve(self, n_bytes: int) -> None:
        """Allocate the file's blocks now (HDF5 gives back what it does not use when it closes the file)."""
        fd = os.open(self.tmp, os.O_RDWR)
        try:
            os.posix_fallocate(fd, 0, n_bytes)
        except OSError as exc:
            if exc.errno in FULL:
                self.f.close()  # HDF5 itself has not failed: closing is safe
                self.f = None
                self._remove_temps()
                raise storage_error(self.out) from None
            # EOPNOTSUPP/EINVAL: a filesystem without reservations; the free-space check must do
        except AttributeError:  # no posix_fallocate (macOS)
            pass
        finally:
            os.close(fd)

    def _write(self, block, start, k):
        for key, arr in block.items():
            self.f[key][start : start + k] = arr

    def _close(self):
        if self.f:
            f, self.f = self.f, None
            f.close()


class _NpzWriter(ActivationWriter):
    """Each key streams into its own ``.npy`` file (header first, then blocks); close zips them without loading."""

    room_factor = 2.02  # the .npy parts and the zip hold the data twice until the parts are removed

    def __init__(self, *args):
        super().__init__(*args)
        self.dir = self.tmp.with_name(self.tmp.name + ".parts")
        self.dir.mkdir()
        self.files = {}
        for key, shape in self.shapes.items():
            f = open(self.dir / f"{key}.npy", "wb")
            dtype = np.dtype(np.int64 if key == "traj_id" else np.float32)
            np.lib.format.write_array_header_2_0(
                f, {"descr": np.lib.format.dtype_to_descr(dtype), "fortran_order": False, "shape": (self.n, *shape)}
            )
            self.files[key] = (f, dtype)

    def _write(self, block, start, k):
        for key, arr in block.items():
            f, dtype = self.files[key]
            f.write(np.ascontiguousarray(arr, dtype=dtype).tobytes())

    def _close(self):
        for f, _ in self.files.values():
            f.close()
        if self.dir.exists() and self.done == self.n:
            with zipfile.ZipFile(self.tmp, "w", zipfile.ZIP_STORED, allowZip64=True) as zf:
                for key in self.shapes:
                    zf.write(self.dir / f"{key}.npy", arcname=f"{key}.npy")
                for key, value in self.meta.items():
                    with zf.open(f"{key}.npy", "w", force_zip64=True) as g:
                        np.lib.format.write_array(g, np.asarray(value))
        remove(self.dir)

    def _remove_temps(self) -> None:
        super()._remove_temps()
        remove(self.tmp.with_name(self.tmp.name + ".parts"))


class _ParquetWriter(ActivationWriter):
    """One row per trajectory; (steps, k) arrays as nested fixed-size lists; constants in the key-value metadata."""

    def __init__(self, *args):
        super().__init__(*args)
        import pyarrow as pa
        import pyarrow.parquet as pq

        self.pa = pa
        fields = []
        for key, shape in self.shapes.items():
            typ = pa.int64() if key == "traj_id" else pa.float32()
            for d in reversed(shape):
                typ = pa.list_(typ, d)
            fields.append(pa.field(key, typ))
        meta = {k: (v if isinstance(v, str) else json.dumps(np.asarray(v).tolist())) for k, v in self.meta.items()}
        self.schema = pa.schema(fields, metadata=meta)
        self.w = pq.ParquetWriter(self.tmp, self.schema, compression="zstd")

    def _write(self, block, start, k):
        cols = []
        for key, shape in self.shapes.items():
            arr = np.ascontiguousarray(block[key]).reshape(-1)
            col = self.pa.array(arr)
            for d in reversed(shape):
                col = self.pa.FixedSizeListArray.from_arrays(col, d)
            cols.append(col)
        self.w.write_table(self.pa.Table.from_arrays(cols, schema=self.schema))

    def _close(self):
        if self.w:
            self.w.close()
            self.w = None


def open_writer(out: str | Path, n: int, shapes: dict[str, tuple[int, ...]], meta: dict) -> ActivationWriter:
    """A streaming writer chosen by the suffix of ``out`` (``.h5``, ``.npz`` or ``.parquet``).

    Raises
    ------
    ConfigError
        For any other suffix or a missing parent directory.
    StorageError
        When the location cannot be written or has no room (see the module docstring).
    """
    out = Path(out)
    cls = {".h5": _H5Writer, ".npz": _NpzWriter, ".parquet": _ParquetWriter}.get(out.suffix.lower())
    if cls is None:
        raise ConfigError(f"expected an output ending in {', '.join(FORMATS)}, got {out.name!r}")
    if not out.parent.is_dir():
        got = "a file" if out.parent.exists() else "none"
        raise ConfigError(f"expected an existing directory for {out}, got {got} at {out.parent}; create the "
                          "directory first")
    try:
        try:
            return cls(out, n, shapes, meta)
        except BaseException:
            # a signal or an error inside the constructor: the writer never existed for the caller to abort
            abort_open_writers(out)
            raise
    except OSError as exc:
        if exc.errno in FULL:
            raise storage_error(out) from None
        raise StorageError(f"expected a writable location for {out}, got {type(exc).__name__}: {exc}") from None
