"""Build the network, the ensembles and the LightningModule from a (resolved) run configuration.

Shared by training, which has the Hydra config, and by export/evaluation, which read the same configuration back
from ``checkpoint["slgcm"]["config"]`` so a checkpoint alone rebuilds the exact architecture.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from slgcm.data.inputs import input_size
from slgcm.errors import CheckpointError, ConfigError
from slgcm.model.cells import HeadDirectionCells, PlaceCells
from slgcm.model.network import GridCellNet

__all__ = ["velocity_input", "build_parts", "build_module", "load_checkpoint", "Loaded", "MOVED_TARGETS", "current_targets"]


#: Where the classes named by the ``_target_`` of a stored config lived before slgcm's modules moved into
#: floors (model, data, training, outputs); checkpoints written before then still load.
MOVED_TARGETS = {
    "slgcm.model.GridCellNet": "slgcm.model.network.GridCellNet",
    "slgcm.ensembles.PlaceCells": "slgcm.model.cells.PlaceCells",
    "slgcm.ensembles.HeadDirectionCells": "slgcm.model.cells.HeadDirectionCells",
    "slgcm.optim.TFRMSProp": "slgcm.model.optim.TFRMSProp",
    "slgcm.module.GridCellModule": "slgcm.training.module.GridCellModule",
    "slgcm.datamodule.TrajectoryDataModule": "slgcm.data.datamodule.TrajectoryDataModule",
    "slgcm.checkpointing.StepCheckpoint": "slgcm.training.checkpointing.StepCheckpoint",
    "slgcm.loggers.ResumableCSVLogger": "slgcm.training.loggers.ResumableCSVLogger",
    "slgcm.callbacks.ActivationSnapshots": "slgcm.outputs.snapshots.ActivationSnapshots",
}


def current_targets(config: Any) -> Any:
    """A copy of a stored run config (nested dicts and lists) with every moved ``_target_`` renamed."""
    if isinstance(config, dict):
        return {k: MOVED_TARGETS.get(v, v) if k == "_target_" and isinstance(v, str) else current_targets(v)
                for k, v in config.items()}
    if isinstance(config, list):
        return [current_targets(v) for v in config]
    return config


def _cfg(cfg) -> DictConfig:
    return cfg if isinstance(cfg, DictConfig) else OmegaConf.create(cfg)


def velocity_input(cfg) -> str:
    """``data.velocity_input`` of a run config; ``egocentric`` where it has none (checkpoints from before the key)."""
    data = _cfg(cfg).get("data") or {}
    return str(data.get("velocity_input") or "egocentric")


def build_parts(cfg, extent, geometry: str | None = None) -> tuple[PlaceCells, HeadDirectionCells, GridCellNet]:
    """Place cells over ``extent`` ((2, 2) metres), head-direction cells and the network sized to them.

    ``geometry`` is the JSON of the dataset's ``geometry`` block (:meth:`slgcm.model.geometry.Geometry.to_json`), as
    the manifest gives it at training and the checkpoint's ``slgcm`` section at export: the place cells then fill
    the arena's free area. It is passed only when there is one, so that a run without it builds what it always did.

    The network's ``input_size`` is that of ``data.velocity_input`` (3, 2 or 5; :mod:`slgcm.data.inputs`),
    whatever ``model.net.input_size`` says, and the mode is kept on the network as ``net.velocity_input`` so that
    :func:`slgcm.outputs.export.run_network` feeds it the same input.
    """
    cfg = _cfg(cfg)
    extent = np.asarray(extent, dtype=np.float64).tolist()
    arena = {"extent": extent} if geometry is None else {"extent": extent, "geometry": geometry}
    place = instantiate(cfg.cells.place, **arena)
    hd = instantiate(cfg.cells.head_direction)
    mode = velocity_input(cfg)
    net = instantiate(cfg.model.net, n_place=place.n_cells, n_hd=hd.n_cells, input_size=input_size(mode))
    net.velocity_input = mode
    return place, hd, net


def build_module(cfg, extent, run_config: dict | None = None, geometry: str | None = None):
    """The :class:`~slgcm.training.module.GridCellModule` of a run, with its optimiser and schedule as partials
    (``geometry``: see :func:`build_parts`)."""
    cfg = _cfg(cfg)
    place, hd, net = build_parts(cfg, extent, geometry)
    optimizer = instantiate(cfg.optim)
    scheduler = instantiate(cfg.scheduler) if cfg.get("scheduler") else None
    module_cfg = OmegaConf.masked_copy(cfg.model, [k for k in cfg.model if k != "net"])
    noise = list(module_cfg.get("input_noise_std") or [])
    if any(float(x) != 0.0 for x in noise) and len(noise) != net.lstm.input_size:
        raise ConfigError(f"expected model.input_noise_std to have {net.lstm.input_size} values for "
                          f"data.velocity_input={velocity_input(cfg)}, got {noise}; give one std per input")
    module = instantiate(module_cfg, net=net, place=place, hd=hd, optimizer=optimizer, scheduler=scheduler,
                         _convert_="all")
    # Assigned after instantiate, which would otherwise build every _target_ inside the stored config.
    module.run_config = run_config or {}
    return module


@dataclass
class Loaded:
    """A trained network rebuilt from a checkpoint (dropout off, on the CPU)."""

    net: GridCellNet
    place: PlaceCells
    hd: HeadDirectionCells
    config: dict
    seed: int | None
    global_step: int
    decode_k: int


def load_checkpoint(path: str | Path) -> Loaded:
    """Rebuild the network and ensembles stored in a checkpoint written by ``slgcm-train``.

    Raises
    ------
    CheckpointError
        When the file is missing, unreadable or lacks the ``slgcm`` section.
    """
    path = Path(path)
    if not path.is_file():
        what = "which is a folder" if path.is_dir() else "which does not exist"
        raise CheckpointError(f"expected a checkpoint file, got {str(path)!r} {what}")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # noqa: BLE001 - any unpickling failure means "not a checkpoint"
        raise CheckpointError(f"expected a torch checkpoint at {path}, got an unreadable file ({exc})") from None
    meta = ckpt.get("slgcm") if isinstance(ckpt, dict) else None
    if not meta or "config" not in meta:
        raise CheckpointError(f"expected a checkpoint written by slgcm-train, got {path} without an 'slgcm' section")
    cfg = current_targets(meta["config"])
    try:
        # checkpoints of datasets without a geometry (and from before geometries) have no "geometry"
        place, hd, net = build_parts(cfg, meta["extent"], meta.get("geometry"))
        state = ckpt["state_dict"]
        for prefix, mod in (("net.", net), ("place.", place), ("hd.", hd)):
            mod.load_state_dict({k[len(prefix):]: v for k, v in state.items() if k.startswith(prefix)})
            mod.eval()
        return Loaded(net=net, place=place, hd=hd, config=cfg, seed=meta.get("seed"),
                      global_step=int(ckpt.get("global_step", 0)), decode_k=int(cfg["model"].get("decode_k", 3)))
    except Exception as exc:  # noqa: BLE001 - a damaged slgcm section: any failure to rebuild means the same
        why = " ".join(str(exc).split())[:120]
        raise CheckpointError(f"expected a checkpoint written by slgcm-train, got {path} whose network cannot be "
                              f"rebuilt ({type(exc).__name__}: {why}); the file is damaged or from another slgcm "
                              "version") from None
