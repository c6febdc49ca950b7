"""Activation snapshots during training: the files behind gridness-versus-training-time curves."""

from __future__ import annotations

from pathlib import Path

import lightning as L
import numpy as np

from slgcm.outputs.export import export_meta, export_shapes, iter_split, run_network
from slgcm.outputs.writers import open_writer

__all__ = ["ActivationSnapshots"]


class ActivationSnapshots(L.Callback):
    """Every ``every_n_steps`` optimiser steps, write the activations of a fixed set of trajectories.

    The files ``dirpath/step_XXXXXXXX.npz`` have the layout of ``slgcm-export`` (docs/activations.md), with dropout
    off, so each one can be scored by gridstats as it is. The first ``n_trajectories`` of ``split`` (file order)
    are used at every snapshot, so the curves compare the same samples; a snapshot is also taken at step 0.

    Parameters
    ----------
    dirpath : str
        Output directory (created on first use).
    every_n_steps : int or None
        Snapshot period in optimiser steps; ``None`` or 0 switches the callback off.
    n_trajectories : int
        Trajectories per snapshot.
    split : str
        Dataset split to read from.
    """

    def __init__(self, dirpath: str, every_n_steps: int | None = None, n_trajectories: int = 2000,
                 split: str = "eval"):
        self.dirpath, self.every = Path(dirpath), int(every_n_steps or 0)
        self.n_trajectories, self.split = int(n_trajectories), split
        self._data: dict[str, np.ndarray] | None = None

    def _load(self, trainer) -> dict[str, np.ndarray]:
        if self._data is None:
            dm = trainer.datamodule
            blocks = list(iter_split(dm.manifest, self.split, max_trajectories=self.n_trajectories,
                                     velocity_field=dm.velocity_field, verify=dm.verify))
            self._data = {k: np.concatenate([b[k] for b in blocks]) for k in blocks[0]}
        return self._data

    def _snapshot(self, trainer, module) -> None:
        if trainer.global_rank != 0:
            return
        data = self._load(trainer)
        dm, net = trainer.datamodule, module.net
        meta = export_meta(module.place, module.hd, dm.extent, module.run_config,
                           module.run_config.get("seed"), trainer.global_step, dm.manifest.dt, self.split,
                           dm.manifest.geometry)
        n = len(data["ego_vel"])
        self.dirpath.mkdir(parents=True, exist_ok=True)
        out = self.dirpath / f"step_{trainer.global_step:08d}.npz"
        with open_writer(out, n, export_shapes(net, dm.manifest.T), meta) as w:
            for s in range(0, n, 500):
                w.write(run_network(net, module.place, module.hd,
                                    {k: v[s : s + 500] for k, v in data.items()}, module.decode_k))
            w.close()

    def on_train_start(self, trainer, pl_module) -> None:
        if self.every and trainer.global_step == 0:
            self._snapshot(trainer, pl_module)

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        if self.every and trainer.global_step % self.every == 0:
            self._snapshot(trainer, pl_module)
