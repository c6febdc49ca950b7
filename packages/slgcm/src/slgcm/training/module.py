"""Thin LightningModule: targets from the ensembles, the loss, metrics and the optimiser around ``GridCellNet``."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import lightning as L
import torch

from slgcm.errors import ConfigError, TrainingError
from slgcm.model.cells import HeadDirectionCells, PlaceCells
from slgcm.model.loss import (
    DEFAULT_DECAYED,
    activity_penalty,
    l2_penalty,
    readout_cross_entropy,
    recurrent_penalty,
)
from slgcm.model.network import Features, GridCellNet, NetOutput
from slgcm.model.softmax import softmax
from slgcm.training.lightning_internals import logging_step_loop

__all__ = ["GridCellModule", "NonFiniteWatch", "wrap_angle"]


def wrap_angle(a: torch.Tensor) -> torch.Tensor:
    """Wrap angles (rad) to [−π, π)."""
    return torch.remainder(a + math.pi, 2 * math.pi) - math.pi


class NonFiniteWatch:
    """The first training step whose loss was not finite, kept on the loss's device so that recording it does not
    synchronise with an accelerator; :meth:`raise_if_seen` reads it (one synchronisation) and raises."""

    def __init__(self):
        self.first: torch.Tensor | None = None  # [step, loss, place, head direction]; step −1 while all finite

    def record(self, step: int, terms: dict[str, torch.Tensor]) -> None:
        vals = torch.stack([terms["loss"], terms["loss_pc"], terms["loss_hd"]]).detach().float()
        # float32 holds every step number exactly up to 2^24 (16.7 million steps)
        row = torch.cat([torch.full_like(vals[:1], float(step)), vals])
        if self.first is None or self.first.device != row.device:
            self.first = torch.full_like(row, -1.0)
        seen = self.first[0] >= 0
        self.first = torch.where(seen | torch.isfinite(vals[0]), self.first, row)

    def raise_if_seen(self) -> None:
        if self.first is None or not bool(self.first[0] >= 0):
            return
        step, loss, pc, hd = self.first.tolist()
        raise TrainingError(
            f"expected a finite loss, got {loss} at step {int(step)} (place {pc}, head direction {hd}); lower "
            f"optim.lr, clip the gradients (trainer.gradient_clip_val) or check the cell targets (cells.*)"
        )


def sync_logging_step(trainer) -> None:
    """Set Lightning's count of logged optimiser steps from ``global_step`` (one optimiser: they are equal).

    Lightning's restore from a checkpoint saved after a validation leaves that count one off (it assumes the save
    came before its increment), so the rows of a resumed run would be logged one step late; see
    :meth:`GridCellModule.on_train_batch_start`.
    """
    logging_step_loop(trainer)._batches_that_stepped = trainer.global_step


class GridCellModule(L.LightningModule):
    """Train a :class:`~slgcm.model.network.GridCellNet` on place- and head-direction-cell targets.

    Parameters
    ----------
    net : GridCellNet
    place : PlaceCells
    hd : HeadDirectionCells
    optimizer : callable
        ``params -> torch.optim.Optimizer`` (a Hydra ``_partial_``).
    scheduler : callable or None
        ``optimizer -> LRScheduler`` (a Hydra ``_partial_``), stepped every ``scheduler_interval``.
    weight_decay : float
        L2 coefficient λ of ``λ · Σ ½||w||²`` over ``decayed`` (DeepMind: 1e-5 intended, 0 in effect).
    decayed : sequence of str
        Parameter names of ``net`` that carry weight decay.
    input_noise_std : sequence of 3 float
        Standard deviation of Gaussian noise added to each input component during training only.
    decode_k : int
        The decoded position is the mean of the centres of the ``decode_k`` most probable place cells.
    pc_loss_weight, hd_loss_weight : float
        Weights of the place and head-direction cross-entropies in the loss (DeepMind: 1 and 1). Difference-of-
        softmaxes targets are nearly uniform (a network can gain only about 0.1 nats over their marginal), so
        their place term is dwarfed by the head-direction term unless it is weighted up.
    hd_loss_start_step : int
        Training step from which the head-direction term counts (weight 0 before it; default 0: from the start).
        With difference-of-softmaxes targets even a small head-direction term stops the place loss from being
        learned, but added once the place code has formed it keeps the code and gives head-direction units
        (docs/results.md, "The `fast` recipe").
    scheduler_interval : {"step", "epoch"}
    run_config : dict or None
        Resolved run configuration, stored in every checkpoint (``checkpoint["slgcm"]``) for export.
    """

    input_noise_std: torch.Tensor  # (3,) float32: std of the noise added to each velocity input (a buffer)

    def __init__(self, net: GridCellNet, place: PlaceCells, hd: HeadDirectionCells, optimizer: Callable,
                 scheduler: Callable | None = None, weight_decay: float = 0.0,
                 decayed: Sequence[str] = DEFAULT_DECAYED, input_noise_std: Sequence[float] = (0.0, 0.0, 0.0),
                 decode_k: int = 3, scheduler_interval: str = "step", run_config: dict | None = None,
                 pc_loss_weight: float = 1.0, hd_loss_weight: float = 1.0, hd_loss_start_step: int = 0,
                 recurrent_l2: float = 0.0, activity_l2: float = 0.0):
        super().__init__()
        for name, w in (("pc_loss_weight", pc_loss_weight), ("hd_loss_weight", hd_loss_weight),
                        ("recurrent_l2", recurrent_l2), ("activity_l2", activity_l2)):
            if not (math.isfinite(float(w)) and float(w) >= 0):
                raise ConfigError(f"expected model.{name} to be a finite number >= 0, got {w!r}")
        if isinstance(hd_loss_start_step, bool) or not isinstance(hd_loss_start_step, int) or hd_loss_start_step < 0:
            raise ConfigError(f"expected model.hd_loss_start_step to be a whole number of steps >= 0, "
                              f"got {hd_loss_start_step!r}; give an integer such as model.hd_loss_start_step=20000")
        self.pc_loss_weight, self.hd_loss_weight = float(pc_loss_weight), float(hd_loss_weight)
        self.hd_loss_start_step = hd_loss_start_step
        self.recurrent_l2, self.activity_l2 = float(recurrent_l2), float(activity_l2)
        self.net, self.place, self.hd = net, place, hd
        self.optimizer_fn, self.scheduler_fn, self.scheduler_interval = optimizer, scheduler, scheduler_interval
        self.weight_decay, self.decayed, self.decode_k = float(weight_decay), tuple(decayed), int(decode_k)
        self.register_buffer("input_noise_std", torch.as_tensor(list(input_noise_std), dtype=torch.float32))
        self.run_config = run_config or {}
        self._nonfinite = NonFiniteWatch()
        #: when to read the loss's finiteness (training_step): None defers to logged steps and checkpoints on
        #: non-CPU devices and checks every step on a CPU; True always defers (the tests use it on a CPU); False
        #: checks every step everywhere
        self.defer_loss_check: bool | None = None

    @property
    def attached_trainer(self) -> L.Trainer | None:
        """The Trainer running this module, or ``None`` when it is used on its own (e.g. in a test)."""
        try:
            return self.trainer
        except RuntimeError:  # Lightning: "... is not attached to a `Trainer`"
            return None

    def features(self, batch: dict[str, torch.Tensor]) -> Features:
        """LSTM states and linear-layer activations for a batch (keys ``init_pos``, ``init_hd``, ``ego_vel``);
        input noise is added in training mode only."""
        vel = batch["ego_vel"]
        if self.training and bool((self.input_noise_std > 0).any()):
            vel = vel + torch.randn_like(vel) * self.input_noise_std
        return self.net.features(vel, self.place.code(batch["init_pos"]), self.hd.code(batch["init_hd"]))

    def forward(self, batch: dict[str, torch.Tensor]) -> NetOutput:
        """Network outputs for a batch: :meth:`features`, then the readouts."""
        return self.net.outputs(self.features(batch))

    def losses(self, batch: dict[str, torch.Tensor], readout_input: torch.Tensor,
               bottleneck: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        """Place, head-direction and L2 terms (nats, mean over batch and time) and ``loss`` =
        ``pc_loss_weight · loss_pc + w_hd · loss_hd + l2 [+ recurrent_l2_term + activity_l2_term]``, where ``w_hd``
        is ``hd_loss_weight`` from step ``hd_loss_start_step`` on and 0 before it (:meth:`hd_weight`).

        ``readout_input`` (B, T, bottleneck_size) is ``features(batch).readout_input``; the readouts are applied
        inside the fused loss (:func:`~slgcm.model.loss.readout_cross_entropy`). ``bottleneck`` (the same shape,
        before dropout) is needed only when ``activity_l2`` > 0. The two optional terms
        (:func:`~slgcm.model.loss.recurrent_penalty`, :func:`~slgcm.model.loss.activity_penalty`) are added, and
        reported, only when their coefficient is > 0, so a run without them computes exactly what it did before."""
        loss_pc, loss_hd = readout_cross_entropy(
            readout_input, (self.net.pc_head, self.net.hd_head),
            (self.place.code(batch["target_pos"]), self.hd.code(batch["target_hd"])))
        l2 = l2_penalty(self.net, self.weight_decay, self.decayed)
        loss = self.pc_loss_weight * loss_pc + self.hd_weight() * loss_hd + l2
        terms = {"loss_pc": loss_pc, "loss_hd": loss_hd, "l2": l2}
        if self.recurrent_l2 > 0:
            terms["recurrent_l2"] = recurrent_penalty(self.net.lstm, self.recurrent_l2)
            loss = loss + terms["recurrent_l2"]
        if self.activity_l2 > 0:
            if bottleneck is None:
                raise ConfigError("expected the linear-layer activations for model.activity_l2 > 0, got none; "
                                  "pass features(batch).bottleneck to losses()")
            terms["activity_l2"] = activity_penalty(bottleneck, self.activity_l2)
            loss = loss + terms["activity_l2"]
        return {"loss": loss, **terms}

    def hd_weight(self) -> float:
        """The head-direction term's weight at the trainer's current step (step 0 without a trainer).

        ``global_step`` in ``training_step`` is the number of optimiser steps already taken, so the term counts
        from the ``hd_loss_start_step``-th step (0-based) on, and a resumed run continues the schedule. A
        validation inside ``fit`` uses the weight of the step it follows; a separate ``Trainer.validate`` starts
        at step 0 and so leaves the term out when ``hd_loss_start_step`` > 0 (slgcm's own export and eval never
        use this loss)."""
        trainer = self.attached_trainer
        step = trainer.global_step if trainer is not None else 0
        return self.hd_loss_weight if step >= self.hd_loss_start_step else 0.0

    @torch.no_grad()
    def decode(self, out: NetOutput) -> tuple[torch.Tensor, torch.Tensor]:
        """Decoded positions (B, T, 2) in metres and headings (B, T) in radians."""
        # top-k of logits equals top-k of the softmax, so the softmax is skipped for positions.
        pos = self.place.decode(out.pc_logits.float(), self.decode_k)
        hd = self.hd.decode(softmax(out.hd_logits.float()))
        return pos, hd

    def on_train_batch_start(self, batch, batch_idx) -> None:
        # Lightning logs at its loop's count of optimiser steps, which its restore from a checkpoint saved at the
        # run's last step after a validation sets one too high (it assumes the count was saved before its
        # increment): every row of a resumed run was then one step late, and no train row was written at all
        # (they are logged when (step + 1) % log_every_n_steps == 0, Lightning writes when its count + 1 is).
        # With one optimiser the count is global_step, so it is set from it.
        trainer = self.attached_trainer
        if trainer is not None:
            sync_logging_step(trainer)

    def training_step(self, batch, batch_idx):
        f = self.features(batch)
        terms = self.losses(batch, f.readout_input, f.bottleneck)
        trainer = self.attached_trainer
        step = trainer.global_step if trainer is not None else 0
        # log_every_n_steps is set on the Trainer by Lightning's logger connector (checked by check_trainer)
        every = trainer.log_every_n_steps if trainer is not None else 1  # type: ignore[attr-defined]
        log_now = trainer is None or (step + 1) % max(1, every) == 0
        # Stop at the first non-finite loss: every later step and checkpoint would be NaN too. Reading the flag
        # is free on a CPU but waits for the whole queued step on an accelerator, so there it is recorded on the
        # device and read on logged steps and before every checkpoint.
        self._nonfinite.record(step, terms)
        defer = self.defer_loss_check
        if defer is None:
            defer = terms["loss"].device.type != "cpu"
        if log_now or not defer:
            self._nonfinite.raise_if_seen()
        # Lightning's log_dict costs ~1 ms per call on a CPU, and its loggers only write the steps where
        # (step + 1) % log_every_n_steps == 0, so the other steps need not log at all.
        if log_now:
            self.log_dict({f"train/{k}": v.detach() for k, v in terms.items()}, on_step=True, on_epoch=False,
                          prog_bar=False, batch_size=batch["ego_vel"].shape[0])
        return terms["loss"]

    def validation_step(self, batch, batch_idx):
        f = self.features(batch)
        terms = self.losses(batch, f.readout_input, f.bottleneck)
        pos, hd = self.decode(self.net.outputs(f))
        pos_err = (pos - batch["target_pos"]).norm(dim=-1).mean() * 100.0
        hd_err = wrap_angle(hd - batch["target_hd"]).abs().mean() * (180.0 / math.pi)
        metrics = {f"val/{k}": v for k, v in terms.items()}
        metrics.update({"val/pos_err_cm": pos_err, "val/hd_err_deg": hd_err})
        self.log_dict(metrics, on_step=False, on_epoch=True, prog_bar=True, sync_dist=True,
                      batch_size=batch["ego_vel"].shape[0])

    def configure_optimizers(self):
        optimizer = self.optimizer_fn(self.parameters())
        if self.scheduler_fn is None:
            return optimizer
        return {"optimizer": optimizer,
                "lr_scheduler": {"scheduler": self.scheduler_fn(optimizer), "interval": self.scheduler_interval}}

    def on_train_end(self) -> None:
        self._nonfinite.raise_if_seen()

    def on_save_checkpoint(self, checkpoint: dict) -> None:
        self._nonfinite.raise_if_seen()  # never write NaN weights as a checkpoint to resume from
        checkpoint["slgcm"] = {
            "config": self.run_config,
            "seed": self.run_config.get("seed"),
            "n_place": self.place.n_cells,
            "n_hd": self.hd.n_cells,
            "extent": self.place.extent.tolist(),
            # Random streams, so that ckpt_path=... continues with the dropout masks the run would have drawn.
            "rng": {"dropout": self.net.dropout.rng_state(), "torch": torch.get_rng_state()},
        }
        if self.place.geometry is not None:
            # the arena's free area, so that export rebuilds the same place cells from the checkpoint alone
            checkpoint["slgcm"]["geometry"] = self.place.geometry.to_json()

    def on_load_checkpoint(self, checkpoint: dict) -> None:
        rng = (checkpoint.get("slgcm") or {}).get("rng")
        if rng:
            self.net.dropout.set_rng_state(rng.get("dropout"))
            if rng.get("torch") is not None:
                torch.set_rng_state(rng["torch"])
