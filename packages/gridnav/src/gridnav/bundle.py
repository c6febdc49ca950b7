"""What ``gridnav home`` takes for one network: an export folder, a step-function file, or a checkpoint.

An **export folder** holds the files other packages wrote (docs/gridnav.md, "Inputs"):

| file | written by | needed for |
|---|---|---|
| ``step.pt`` | ``slgcm-export CKPT --step-function step.pt`` | every network estimator |
| ``untrained.pt`` | ``slgcm-export CKPT --untrained --step-function untrained.pt`` | ``untrained`` |
| ``acts.h5`` | ``slgcm-export CKPT --data DIR --out acts.h5`` | ``readout`` (its training pairs) |
| ``scores.parquet`` | ``gridstats score acts.h5 --out scores.parquet`` | the lesion probes (``score_60``) |

A checkpoint (``.ckpt``) is exported into ``OUT/networks/NAME/`` by running those console scripts (``--data`` gives
the dataset for ``acts.h5``); gridnav imports neither slgcm nor gridstats, it runs their commands.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gridnav.errors import GridnavError

__all__ = ["Bundle", "resolve_bundle", "lesion_masks"]


@dataclass(frozen=True)
class Bundle:
    """The files of one network; ``None`` where absent."""

    name: str
    step: Path
    untrained: Path | None
    acts: Path | None
    scores: Path | None


def _script(name: str) -> str:
    beside = Path(sys.executable).parent / name
    found = str(beside) if beside.is_file() else shutil.which(name)
    if not found:
        raise GridnavError(f"expected the {name} command (pip install {name.split('-')[0]}) to export a checkpoint, "
                           "got none on PATH; export the network yourself (docs/gridnav.md, 'Inputs')")
    return found


def _run(cmd: list[str]) -> None:
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        last = (p.stderr.strip().splitlines() or [f"exit {p.returncode}"])[-1]
        raise GridnavError(f"expected {Path(cmd[0]).name} to export the network, got: {last}")


def _export(ckpt: Path, folder: Path, data: Path | None, max_trajectories: int) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    export = _script("slgcm-export")
    if not (folder / "step.pt").is_file():
        _run([export, str(ckpt), "--step-function", str(folder / "step.pt")])
    if not (folder / "untrained.pt").is_file():
        _run([export, str(ckpt), "--untrained", "--step-function", str(folder / "untrained.pt")])
    if data is not None:
        if not (folder / "acts.h5").is_file():
            _run([export, str(ckpt), "--data", str(data), "--out", str(folder / "acts.h5"), "--max-trajectories",
                  str(max_trajectories)])
        if not (folder / "scores.parquet").is_file():
            _run([_script("gridstats"), "score", str(folder / "acts.h5"), "--out", str(folder / "scores.parquet")])


def _name(path: Path) -> str:
    if path.suffix == ".ckpt" and path.parent.name == "checkpoints":
        return path.parent.parent.name
    return path.stem if path.is_file() else path.name


def resolve_bundle(path: str | Path, out: Path, *, data: str | Path | None = None,
                   max_trajectories: int = 500) -> Bundle:
    """The :class:`Bundle` of a folder, a step-function ``.pt`` or a ``.ckpt`` (exported into ``out/networks``)."""
    path = Path(path)
    if not path.exists():
        raise GridnavError(f"expected an export folder, a step-function .pt or a checkpoint .ckpt, got nothing at "
                           f"{path}")
    name = _name(path)
    if path.is_file() and path.suffix == ".ckpt":
        folder = out / "networks" / name
        _export(path, folder, Path(data) if data else None, max_trajectories)
    elif path.is_file():
        return Bundle(name, path, None, None, None)
    else:
        folder = path
    if not (folder / "step.pt").is_file():
        raise GridnavError(f"expected {folder}/step.pt (slgcm-export CKPT --step-function step.pt), got none")

    def opt(fname: str) -> Path | None:
        return folder / fname if (folder / fname).is_file() else None

    return Bundle(name, folder / "step.pt", opt("untrained.pt"), opt("acts.h5"), opt("scores.parquet"))


def lesion_masks(scores: Path, units: int, *, fraction: float = 0.25, seed: int = 0) -> dict[str, np.ndarray]:
    """``{"lesion_top": ..., "lesion_random": ...}``, (U,) float32 masks that silence a ``fraction`` of the units.

    ``lesion_top`` silences the units of highest 60° gridness (``score_60`` of a gridstats score table; NaN counts
    as lowest), ``lesion_random`` as many drawn at random (``seed``).
    """
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(scores, columns=["unit", "score_60"]).to_pydict()
    except Exception as exc:  # noqa: BLE001 - any failure: not a score table
        raise GridnavError(f"expected a gridstats score table with unit and score_60, got {scores} ({exc})") from None
    unit = np.asarray(table["unit"], dtype=np.int64)
    if sorted(unit.tolist()) != list(range(units)):
        raise GridnavError(f"expected scores of units 0..{units - 1} (the network's linear layer), got "
                           f"{len(unit)} rows in {scores}; score the network's own activations file")
    score = np.full(units, -np.inf)
    score[unit] = np.nan_to_num(np.asarray(table["score_60"], dtype=np.float64), nan=-np.inf)
    k = int(round(fraction * units))
    top = np.argsort(-score, kind="stable")[:k]
    rand = np.random.default_rng(seed).choice(units, k, replace=False)
    masks = {}
    for probe, idx in (("lesion_top", top), ("lesion_random", rand)):
        m = np.ones(units, dtype=np.float32)
        m[idx] = 0.0
        masks[probe] = m
    return masks
