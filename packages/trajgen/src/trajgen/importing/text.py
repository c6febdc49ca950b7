"""Readers of text and array pose logs: TUM, KITTI, CSV with named columns, NumPy ``.npz``.

Each returns a :class:`~trajgen.importing.log.PoseLog` in metres, seconds and radians on the ground plane.
Conventions (docs/trajgen.md, "Importing real trajectories"):

- TUM: ``t x y z qx qy qz qw`` per line, ``#`` comments; plane ``xy`` takes (x, y) and the yaw of the body x
  axis, plane ``xz`` (x, z) and the heading of the body z axis (a camera's optical axis).
- KITTI: 12 numbers per line, the row-major 3×4 pose [R | t] of the camera in the first camera's frame (x right,
  y down, z forward), plus a times file of one stamp per pose. The ground is the x–z plane: positions (x, z),
  heading ``atan2(R22, R02)`` (the optical axis), counter-clockwise seen from above; plane ``xy`` takes (x, y)
  and ``atan2(R10, R00)``.
- CSV: a header row; ``--columns t,x,y[,yaw]`` names the columns of the stamp (s), the position (m) and, if
  given, the heading (rad).
- npz: arrays ``t`` (n,), ``pos`` (n, 2) and optionally ``hd`` or ``yaw`` (n,).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from trajgen.errors import SourceError
from trajgen.importing.log import PoseLog, project, yaw_of_quaternion


def read_numbers(path: Path, n_cols: int, what: str) -> np.ndarray:
    """The (n, n_cols) float64 table of a whitespace-separated text file with ``#`` comments.

    Raises
    ------
    SourceError
        The file cannot be read, a line is not ``n_cols`` numbers, or it holds no row.
    """
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # an empty file warns; it is refused below
            table = np.loadtxt(path, dtype=np.float64, comments="#", ndmin=2)
    except OSError as exc:
        raise SourceError(f"cannot read {path} ({exc.strerror or exc}); check the path") from None
    except (ValueError, UnicodeDecodeError) as exc:
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise SourceError(f"{path}: expected {n_cols} numbers per line ({what}), got unreadable text ({text})") from None
    if table.size == 0:
        raise SourceError(f"{path}: expected lines of {n_cols} numbers ({what}), got no data")
    if table.shape[1] != n_cols:
        raise SourceError(f"{path}: expected {n_cols} numbers per line ({what}), got {table.shape[1]}")
    return table


def read_tum(path: Path, plane: str) -> PoseLog:
    """A TUM trajectory file: ``t x y z qx qy qz qw``."""
    rows = read_numbers(path, 8, "t x y z qx qy qz qw")
    return PoseLog(rows[:, 0].copy(), project(rows[:, 1:4], plane), yaw_of_quaternion(rows[:, 4:8], plane), path.name)


def read_kitti(path: Path, times: Path, plane: str) -> PoseLog:
    """A KITTI pose file (3×4 [R | t] rows) and its times file (one stamp per row, s)."""
    rows = read_numbers(path, 12, "the 3x4 pose matrix, row by row")
    t = read_numbers(times, 1, "one stamp in seconds")[:, 0]
    if len(t) != len(rows):
        raise SourceError(f"--times {times}: expected one stamp per pose row of {path.name} ({len(rows)}), got {len(t)}")
    m = rows.reshape(-1, 3, 4)
    xyz = m[:, :, 3]
    hd = np.arctan2(m[:, 1, 0], m[:, 0, 0]) if plane == "xy" else np.arctan2(m[:, 2, 2], m[:, 0, 2])
    return PoseLog(t.copy(), project(xyz, plane), hd, path.name)


def read_csv(path: Path, columns: tuple[str, ...]) -> PoseLog:
    """A CSV file with a header row; ``columns`` names the t, x, y (and yaw) columns."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    try:
        with pacsv.open_csv(path) as stream:  # the header row, parsed as the table will be (quotes and all)
            names = list(stream.schema.names)
    except UnicodeDecodeError:
        raise SourceError(f"cannot read {path} as CSV (its header is not UTF-8 text)") from None
    except FileNotFoundError:
        raise SourceError(f"cannot read {path} (no such file); check the path") from None
    except (OSError, pa.ArrowException) as exc:
        raise SourceError(f"cannot read {path} as CSV ({str(exc).splitlines()[0]})") from None
    missing = [c for c in columns if c not in names]
    if missing:
        raise SourceError(f"{path}: expected the column(s) {', '.join(missing)} (--columns), got {', '.join(names)}")
    try:
        table = pacsv.read_csv(path, convert_options=pacsv.ConvertOptions(
            include_columns=list(columns), column_types={c: pa.float64() for c in columns}))
    except (OSError, pa.ArrowException) as exc:
        raise SourceError(f"{path}: expected numbers in the columns {', '.join(columns)}, got "
                          f"{str(exc).splitlines()[0]}") from None
    cols = [table[c].to_numpy(zero_copy_only=False).astype(np.float64) for c in columns]
    if any(np.isnan(c).any() for c in cols):  # empty cells arrive as nulls
        raise SourceError(f"{path}: expected a number in every cell of {', '.join(columns)}, got an empty cell")
    hd = cols[3] if len(cols) == 4 else None
    return PoseLog(cols[0], np.stack(cols[1:3], axis=1), hd, path.name)


def read_npz(path: Path) -> PoseLog:
    """A NumPy ``.npz`` with ``t`` (n,) s, ``pos`` (n, 2) m and optionally ``hd`` or ``yaw`` (n,) rad."""
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: np.asarray(z[k]) for k in z.files}
    except (OSError, ValueError, EOFError) as exc:
        raise SourceError(f"cannot read {path} as .npz ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") from None
    missing = [k for k in ("t", "pos") if k not in arrays]
    if missing:
        raise SourceError(f"{path}: expected the arrays t (n,) and pos (n, 2), got {', '.join(sorted(arrays)) or 'none'}")
    t, pos = arrays["t"], arrays["pos"]
    hd = arrays.get("hd", arrays.get("yaw"))
    n = len(t) if t.ndim == 1 else -1
    if t.ndim != 1 or pos.shape != (n, 2) or (hd is not None and hd.shape != (n,)):
        got = f"t {t.shape}, pos {pos.shape}" + (f", heading {hd.shape}" if hd is not None else "")
        raise SourceError(f"{path}: expected t (n,), pos (n, 2) and a heading (n,), got {got}")
    try:
        return PoseLog(t.astype(np.float64), pos.astype(np.float64), None if hd is None else hd.astype(np.float64),
                       path.name)
    except (TypeError, ValueError):
        raise SourceError(f"{path}: expected numeric arrays, got t {t.dtype}, pos {pos.dtype}") from None
