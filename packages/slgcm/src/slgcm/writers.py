"""Streaming writers of activation files (``.h5``, ``.npz``, ``.parquet``) in the layout of docs/activations.md.

A writer is created with the per-trajectory shape of every array key and the total number of trajectories, takes
blocks of trajectories in order with :meth:`write`, and only on :meth:`close` renames its temporary file to the
final name, so an interrupted export never leaves a file that looks complete.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from slgcm.errors import ConfigError

__all__ = ["ActivationWriter", "open_writer", "FORMATS"]

FORMATS = (".h5", ".npz", ".parquet")


class ActivationWriter:
    """Base class: per-trajectory arrays ``arrays`` (shape (N, ...)) plus constant ``meta`` arrays and strings."""

    def __init__(self, out: Path, n: int, shapes: dict[str, tuple[int, ...]], meta: dict):
        self.out, self.n, self.shapes, self.meta = Path(out), int(n), shapes, meta
        self.tmp = self.out.with_name(f".{self.out.name}.tmp-{os.getpid()}")
        self.done = 0
        self.closed = False

    def write(self, block: dict[str, np.ndarray]) -> None:
        k = len(next(iter(block.values())))
        if self.done + k > self.n:
            raise ValueError(f"expected at most {self.n} trajectories, got {self.done + k}")
        self._write(block, self.done, k)
        self.done += k

    def close(self) -> Path:
        if self.done != self.n:
            raise ValueError(f"expected {self.n} trajectories written, got {self.done}")
        self._close()
        os.replace(self.tmp, self.out)
        self.closed = True
        return self.out

    def abort(self) -> None:
        if self.closed:  # already complete under its final name: nothing to undo
            return
        self.closed = True
        try:
            self._close()
        finally:
            self.tmp.unlink(missing_ok=True)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            self.abort()


class _H5Writer(ActivationWriter):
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

    def _write(self, block, start, k):
        for key, arr in block.items():
            self.f[key][start : start + k] = arr

    def _close(self):
        if self.f:
            self.f.close()
            self.f = None


class _NpzWriter(ActivationWriter):
    """Each key streams into its own ``.npy`` file (header first, then blocks); close zips them without loading."""

    def __init__(self, *args):
        super().__init__(*args)
        self.dir = Path(tempfile.mkdtemp(prefix=".npz-", dir=self.out.parent))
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
        for p in self.dir.glob("*.npy"):
            p.unlink()
        self.dir.rmdir()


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
    """
    out = Path(out)
    cls = {".h5": _H5Writer, ".npz": _NpzWriter, ".parquet": _ParquetWriter}.get(out.suffix.lower())
    if cls is None:
        raise ConfigError(f"expected an output ending in {', '.join(FORMATS)}, got {out.name!r}")
    if not out.parent.is_dir():
        raise ConfigError(f"expected an existing directory for {out}, got none; create {out.parent} first")
    try:
        return cls(out, n, shapes, meta)
    except OSError as exc:
        raise ConfigError(f"expected a writable location for {out}, got {type(exc).__name__}: {exc}") from None
