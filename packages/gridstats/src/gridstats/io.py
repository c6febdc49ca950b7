"""Files in and out: activations files (``.npy``, ``.npz``, HDF5, Parquet) in, score tables (Parquet, CSV) out.

The readers live in :mod:`gridstats.activations` (checks) and :mod:`gridstats._formats` (one reader per
format), the path checks in :mod:`gridstats._files`; this module is where callers find them all. Every output
is written atomically (:mod:`gridstats._atomic`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

from ._atomic import atomic_write, write_bytes
from ._files import check_input_file, check_output_folder
from ._formats import KEYS, SUFFIXES
from ._validation import GridstatsInputError
from .activations import read_activations

if TYPE_CHECKING:
    import pyarrow as pa

__all__ = ["read_activations", "write_table", "write_bytes", "check_input_file", "check_output_folder", "KEYS",
           "SUFFIXES"]  # fmt: skip


def write_table(table: pa.Table, path: str | os.PathLike[str]) -> Path:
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
