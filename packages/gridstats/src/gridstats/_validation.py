"""Input checks shared by the public functions.

Every check raises :class:`GridstatsInputError` (a ``ValueError``) with a message of the form
"expected X, got Y" followed by what to do, so that the CLI can print it as one line.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["GridstatsInputError", "GridstatsWarning", "Extent", "FloatArray"]

# ((xmin, xmax), (ymin, ymax)) in metres, with min < max: what check_extent returns.
Extent = tuple[tuple[float, float], tuple[float, float]]
# What most functions return: float64 arrays.
FloatArray = NDArray[np.float64]


class GridstatsInputError(ValueError):
    """Bad input to a gridstats function or to the ``gridstats`` command."""


class GridstatsWarning(UserWarning):
    """A result is undefined for some units (empty, constant or tiny maps) or input was dropped."""


def warn(message: str) -> None:
    warnings.warn(message, GridstatsWarning, stacklevel=3)


def as_float_array(x: Any, *, name: str, min_ndim: int = 1) -> NDArray[np.floating]:
    """Return ``x`` as a floating array, keeping float32 as is (it halves memory on big inputs)."""
    try:
        arr = np.asarray(x)
    except Exception as exc:  # a ragged list, an object that is not array-like
        raise GridstatsInputError(f"expected {name} to be array-like, got {type(x).__name__}: {exc}") from None
    if arr.dtype.kind not in "fiub":
        raise GridstatsInputError(
            f"expected {name} to hold real numbers, got dtype {arr.dtype}; convert it with np.asarray(..., float)"
        )
    if arr.dtype.kind != "f":
        arr = arr.astype(np.float64)
    if arr.ndim < min_ndim:
        raise GridstatsInputError(f"expected {name} with at least {min_ndim} dimensions, got shape {arr.shape}")
    return arr


def check_maps(maps: ArrayLike, *, name: str = "ratemaps") -> NDArray[np.float64]:
    """Return maps as float64 (..., ny, nx) with ny, nx >= 2."""
    arr = as_float_array(maps, name=name, min_ndim=2)
    if arr.shape[-1] < 2 or arr.shape[-2] < 2:
        raise GridstatsInputError(
            f"expected {name} of shape (..., ny, nx) with ny, nx >= 2, got shape {arr.shape}"
        )
    if np.isinf(arr).any():
        raise GridstatsInputError(
            f"expected {name} to be finite or NaN (NaN marks unvisited bins), got {int(np.isinf(arr).sum())} "
            "infinite values; replace them with NaN"
        )
    return arr.astype(np.float64, copy=False)


def check_extent(extent: Any, *, name: str = "extent") -> Extent:
    """Return ((xmin, xmax), (ymin, ymax)) as floats, with min < max."""
    try:
        arr = np.asarray(extent, dtype=np.float64)
    except (TypeError, ValueError):
        raise GridstatsInputError(
            f"expected {name} as ((xmin, xmax), (ymin, ymax)) in metres, got {extent!r}"
        ) from None
    if arr.shape == (4,):
        arr = arr.reshape(2, 2)
    if arr.shape != (2, 2) or not np.isfinite(arr).all() or not (arr[:, 1] > arr[:, 0]).all():
        raise GridstatsInputError(
            f"expected {name} as ((xmin, xmax), (ymin, ymax)) in metres with min < max, got {arr.tolist()}"
        )
    return (float(arr[0, 0]), float(arr[0, 1])), (float(arr[1, 0]), float(arr[1, 1]))


def check_bins(bins: Any, *, name: str = "bins") -> tuple[int, int]:
    """Return (ny, nx) from an int or a pair."""
    b = np.atleast_1d(np.asarray(bins))
    if b.size == 1:
        b = np.repeat(b, 2)
    if b.shape != (2,) or b.dtype.kind not in "iu" or (b < 2).any():
        raise GridstatsInputError(f"expected {name} as an int >= 2 or a pair (ny, nx) of ints >= 2, got {bins!r}")
    return int(b[0]), int(b[1])


def check_positive(value: Any, *, name: str, allow_zero: bool = False) -> float:
    v = float(value)
    if not np.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise GridstatsInputError(f"expected {name} {bound}, got {value!r}")
    return v
