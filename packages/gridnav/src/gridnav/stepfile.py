"""Reading the TorchScript step function that ``slgcm-export --step-function`` writes (docs/step-function.md)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from gridnav.errors import StepFileError

__all__ = ["STEP_FORMAT", "STEP_FORMAT_VERSION", "StepMeta", "load_step_function"]

#: The header's ``format`` and the only version this gridnav reads.
STEP_FORMAT = "slgcm-step-function"
STEP_FORMAT_VERSION = 1
VELOCITY_INPUTS = {"egocentric": 3, "allocentric": 2, "egocentric+heading": 5}


@dataclass(frozen=True)
class StepMeta:
    """The header of a step-function file.

    Attributes
    ----------
    version : int
    dt_s : float
        Step duration the network was trained at (s).
    velocity_input : {"egocentric", "allocentric", "egocentric+heading"}
        What one step's input is (docs/step-function.md).
    input_size, hidden_size, bottleneck_size : int
    place_cell_centres : numpy.ndarray of shape (N, 2), metres
    hd_directions : numpy.ndarray of shape (M,), radians
    extent : numpy.ndarray of shape (2, 2), metres
        ``[[xmin, xmax], [ymin, ymax]]`` of the training arena.
    geometry : dict
        The training arena's free area (the ``geometry`` JSON of datasets/FORMAT.md).
    seed : int
        Training seed (−1: unknown).
    global_step : int
    raw : dict
        The whole header.
    """

    version: int
    dt_s: float
    velocity_input: str
    input_size: int
    hidden_size: int
    bottleneck_size: int
    place_cell_centres: np.ndarray
    hd_directions: np.ndarray
    extent: np.ndarray
    geometry: dict
    seed: int
    global_step: int
    raw: dict


def _meta(header: dict, path: Path) -> StepMeta:
    if header.get("format") != STEP_FORMAT:
        raise StepFileError(f"expected a step-function file (format {STEP_FORMAT!r}), got format "
                            f"{header.get('format')!r} in {path}; write one with slgcm-export CKPT --step-function OUT.pt")
    if header.get("version") != STEP_FORMAT_VERSION:
        raise StepFileError(f"expected step-function format version {STEP_FORMAT_VERSION}, got "
                            f"{header.get('version')!r} in {path}; export it again with this slgcm "
                            "(slgcm-export CKPT --step-function OUT.pt)")
    try:
        meta = StepMeta(
            version=int(header["version"]), dt_s=float(header["dt"]), velocity_input=str(header["velocity_input"]),
            input_size=int(header["input_size"]), hidden_size=int(header["hidden_size"]),
            bottleneck_size=int(header["bottleneck_size"]),
            place_cell_centres=np.asarray(header["place_cell_centres"], dtype=np.float64).reshape(-1, 2),
            hd_directions=np.asarray(header["hd_directions"], dtype=np.float64).reshape(-1),
            extent=np.asarray(header["extent"], dtype=np.float64).reshape(2, 2),
            geometry=dict(header["geometry"]), seed=int(header["seed"]), global_step=int(header["global_step"]),
            raw=header)
    except (KeyError, TypeError, ValueError) as exc:
        raise StepFileError(f"expected a complete step-function header, got one with a bad or missing key "
                            f"({type(exc).__name__}: {exc}) in {path}; export it again") from None
    if VELOCITY_INPUTS.get(meta.velocity_input) != meta.input_size:
        raise StepFileError(f"expected velocity_input in {'/'.join(VELOCITY_INPUTS)} matching input_size, got "
                            f"{meta.velocity_input!r} with {meta.input_size} in {path}; export it again")
    return meta


def load_step_function(path: str | Path) -> tuple[torch.jit.ScriptModule, StepMeta]:
    """Load a step-function file: the TorchScript module (on the CPU, eval mode) and its header.

    Raises
    ------
    StepFileError
        A missing file, one that is not TorchScript or lacks the header, or another format or version.
    """
    path = Path(path)
    if not path.is_file():
        what = "a folder" if path.is_dir() else "nothing"
        raise StepFileError(f"expected a step-function file, got {what} at {path}; "
                            "write one with slgcm-export CKPT --step-function OUT.pt")
    extra = {"meta.json": ""}
    try:
        module = torch.jit.load(str(path), map_location="cpu", _extra_files=extra)
    except Exception as exc:  # noqa: BLE001 - any load failure means "not a TorchScript file"
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise StepFileError(f"expected a TorchScript step-function file, got one torch cannot load ({first}) at "
                            f"{path}; write one with slgcm-export CKPT --step-function OUT.pt") from None
    try:
        header = json.loads(extra["meta.json"] or "null")
    except (ValueError, UnicodeDecodeError):
        header = None
    if not isinstance(header, dict):
        raise StepFileError(f"expected a TorchScript file with a meta.json header, got none in {path}; "
                            "write one with slgcm-export CKPT --step-function OUT.pt")
    module.eval()
    return module, _meta(header, path)
