"""Reading an activations file: :func:`read_activations` checks what the format readers found.

The keys are documented in docs/gridstats.md, section "Activations files". Every way a file can be unusable
(missing, a directory, empty, cut short, damaged, of the wrong dtype or shape) is a
:class:`GridstatsInputError` naming the file.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, TypedDict

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._files import check_input_file
from ._formats import FORMAT, READERS, SUFFIXES, check_numbers, could_not_read, read_error
from ._validation import Extent, GridstatsInputError, check_extent, warn
from .geometry import Geometry, parse_geometry

__all__ = ["read_activations", "ActivationsData"]


class ActivationsData(TypedDict):
    """What :func:`read_activations` returns (see there); samples flattened in order."""

    activations: NDArray[Any]  # (T, U), the file's dtype (float32 stays float32)
    positions: NDArray[Any]  # (T, 2), metres
    headings: NDArray[Any] | None  # (T,), radians
    decoded_positions: NDArray[Any] | None  # (T, 2), metres: a network's position estimate
    extent: Extent | None  # ((xmin, xmax), (ymin, ymax)), metres
    config: dict[str, Any] | None  # the file's 'config' JSON object
    geometry: Geometry | None  # the file's 'geometry' block (the arena's walls and free area), checked
    path: str
    key: str  # the file's key that was read as the activations ("activations" unless asked otherwise)


def _decode(v: Any) -> Any:
    if isinstance(v, np.ndarray) and v.shape == () and v.dtype.kind in "SUO":
        v = v.item()
    if isinstance(v, (bytes, np.bytes_)):
        return bytes(v).decode()
    return v


def _parse_config(v: Any, path: Path) -> dict[str, Any] | None:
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


def _parse_geometry(v: Any, path: Path) -> Geometry | None:
    if v is None:
        return None
    try:
        v = _decode(v)
    except ValueError:  # bytes that are not UTF-8: parse_geometry names them
        pass
    try:
        return parse_geometry(v)
    except GridstatsInputError as exc:
        raise GridstatsInputError(f"{path}: {exc}; store json.dumps(geometry) as datasets/FORMAT.md describes it, "
                                  "or leave it out") from None  # fmt: skip


def read_activations(path: str | os.PathLike[str], *, extent: ArrayLike | None = None,
                     key: str = "activations") -> ActivationsData:  # fmt: skip
    """Read an activations file.

    Parameters
    ----------
    path : str or Path
        ``.npz`` / HDF5 (``.h5``, ``.hdf5``) / Parquet with keys ``activations`` (T, U) or (N, steps, U),
        ``positions`` (..., 2) metres, optional ``headings`` (...) radians, optional ``extent`` (2, 2)
        metres ``[[xmin, xmax], [ymin, ymax]]``, optional ``config`` (a JSON string) and optional ``geometry``
        (the arena's walls and free area as JSON, datasets/FORMAT.md "Arena geometry"). A ``.npy`` holds the
        activations alone, with ``<stem>.positions.npy`` (and ``<stem>.headings.npy``) beside it.
    extent : ((xmin, xmax), (ymin, ymax)), optional, keyword-only
        Overrides the file's extent (and the geometry's ``extent_m``).
    key : str, keyword-only
        The file's array to read as the activations, e.g. ``"lstm"`` (the LSTM hidden state of an slgcm
        export, docs/activations.md) or ``"lstm_cell"``: any per-sample array of shape (N, steps, K) or
        (T, K) matching ``positions``. Default ``"activations"``. A ``.npy`` file has only the activations.

    Returns
    -------
    data : dict
        ``activations`` (T, U), ``positions`` (T, 2), ``headings`` (T,) or None (samples flattened in
        order), ``decoded_positions`` (T, 2) or None (a network's position estimate, metres), ``extent``
        (the given one, else the geometry's ``extent_m``, else the file's ``extent``, else None: then the scorer
        uses the positions' min and max), ``config`` (dict or None), ``geometry``
        (:class:`gridstats.geometry.Geometry` or None), ``path`` and ``key``.

    Raises
    ------
    GridstatsInputError
        For every file that cannot be used, naming it: missing, not a regular file, empty, damaged or cut
        short, a foreign format, a pickled object array, keys missing or of the wrong dtype or shape, an
        invalid extent, config or geometry, or no finite position at all. Every check runs before any warning.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    check_input_file(path, f"an activations file ({FORMAT[suffix]})" if suffix in READERS else "an activations file")
    if suffix not in READERS:
        raise GridstatsInputError(f"expected a file ending in {', '.join(SUFFIXES)}, got {path.name!r}")
    try:
        raw, found = READERS[suffix](path, key)
    except GridstatsInputError:
        raise
    except Exception as exc:
        if not read_error(exc):
            raise
        raise GridstatsInputError(could_not_read(path, suffix, exc)) from None
    if key != "activations" and "activations" not in raw:
        raise GridstatsInputError(f"{path}: expected key '{key}' to score, got keys {sorted(found)}; "
                                  "choose one of them")  # fmt: skip
    for name in ("activations", "positions"):
        if name not in raw:
            hint = f"; put the positions in {path.stem}.positions.npy" if suffix == ".npy" else ""
            raise GridstatsInputError(f"{path}: expected key '{name}', got keys {sorted(raw)}{hint}")
    arrays = {k: np.asarray(raw[k]) for k in ("activations", "positions", "headings", "decoded_positions")
              if raw.get(k) is not None}  # fmt: skip
    for name, arr in arrays.items():
        check_numbers(arr, key if name == "activations" else name, path)
    act, pos = arrays["activations"], arrays["positions"]
    if act.ndim not in (2, 3):
        raise GridstatsInputError(f"{path}: expected '{key}' of shape (T, U) or (N, steps, U), got {act.shape}")
    if act.size == 0:
        raise GridstatsInputError(
            f"{path}: expected '{key}' with at least one sample and one unit, got shape {act.shape}"
        )
    lead = act.shape[:-1]
    if pos.shape != lead + (2,):
        if key != "activations":
            raise GridstatsInputError(f"{path}: expected '{key}' of shape (N, steps, K) matching 'positions' "
                                      f"{pos.shape}, got {act.shape}")  # fmt: skip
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
    geometry = _parse_geometry(raw.get("geometry"), path)
    if extent is None and geometry is not None:
        ext = geometry.extent_m  # the arena's bounding box: the file's 'extent' holds the same numbers
    finite = {}
    sampled: list[tuple[str, NDArray[Any] | None]] = [("positions", pos), ("headings", hd)]
    for name, values in sampled:
        if values is not None and values.dtype.kind == "f" and values.size:
            finite[name] = int(np.isfinite(values).sum())
    if finite.get("positions", 1) == 0:
        raise GridstatsInputError(
            f"{path}: expected finite 'positions', got all {pos.size} values NaN or infinite; nothing can be binned"
        )
    # Reported here by name; the scorer then drops those samples. (Non-finite activations are counted by
    # the binning pass itself, which saves a scan of the largest array.)
    for name, values in sampled:
        if values is not None and name in finite and finite[name] < values.size:
            warn(f"{path}: '{name}' holds {values.size - finite[name]} non-finite values")
    return {
        "activations": act.reshape(-1, act.shape[-1]),
        "positions": pos.reshape(-1, 2),
        "headings": hd,
        "decoded_positions": decoded,
        "extent": ext,
        "config": config,
        "geometry": geometry,
        "path": str(path),
        "key": key,
    }
