"""Checkpoints that survive kills and full disks, and agree with the metrics log.

:class:`AtomicCheckpointIO` (a Lightning ``CheckpointIO`` plugin) saves atomically in the checkpoint's own folder.

Lightning's ``TorchCheckpointIO`` saves through an fsspec transaction, which writes the file in ``$TMPDIR`` and
moves it into place when done. When the run folder is on another filesystem than ``$TMPDIR`` (shared scratch and
a local ``/tmp``, the usual cluster layout) that move is a copy over ``last.ckpt``, and a kill during the copy
left ``last.ckpt`` truncated: the run could not resume (6 of 6 trials). :class:`AtomicCheckpointIO` writes to a
temporary name in the checkpoint's own folder, fsyncs it, renames it over the old file and fsyncs the folder, so
at every moment ``last.ckpt`` is either the previous checkpoint or the new one, whole. A full disk leaves the
previous checkpoint intact and raises :class:`~slgcm.errors.StorageError` (one line naming the filesystem).

:class:`StepCheckpoint` makes the metrics log agree with every checkpoint. Lightning's ``ModelCheckpoint`` saves
at the end of the training batch, before that batch's rows (its training losses, and the validation that follows
it) are logged: a kill right after a checkpoint lost those rows for good, since the resumed run starts after them.
:class:`StepCheckpoint` saves a step that is followed by a validation (the default: checkpoints every
``val_check_interval`` steps) at the end of that validation, and has the loggers write what they hold first, so
every row up to the checkpoint's step is on disk before the checkpoint is; a resumed run drops the rows after its
checkpoint's step (:mod:`slgcm.training.loggers`) and logs them again, so none is lost and none doubled. A step saved
without a validation after it (``trainer.limit_val_batches=0``, or ``every_n_train_steps`` that
``val_check_interval`` does not divide) is saved as Lightning does, and a kill right after it can still lose that
one batch's training row.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from lightning.pytorch.callbacks import Callback, ModelCheckpoint
from lightning.pytorch.plugins.io import TorchCheckpointIO

from slgcm.atomic import atomic_path

__all__ = ["AtomicCheckpointIO", "StepCheckpoint", "StopOnSigterm"]


class AtomicCheckpointIO(TorchCheckpointIO):
    """``TorchCheckpointIO`` whose saves are atomic within the checkpoint's folder (see the module docstring).

    Local paths only; a URL (``s3://...``) is handed to Lightning's own implementation.
    """

    def save_checkpoint(self, checkpoint, path, storage_options=None) -> None:
        if storage_options is not None:
            raise TypeError(f"{type(self).__name__} takes no storage_options, got {storage_options!r}")
        if "://" in str(path):
            return super().save_checkpoint(checkpoint, path)
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as f:
                torch.save(checkpoint, f)


def _validation_follows(trainer) -> bool:
    """Whether Lightning runs a validation right after the current training batch (step-based validation)."""
    n_val = trainer.num_val_batches
    n_val = sum(n_val) if isinstance(n_val, list) else n_val
    every = trainer.val_check_batch
    return (bool(trainer.enable_validation) and bool(n_val) and trainer.check_val_every_n_epoch is None
            and isinstance(every, int) and every > 0 and trainer.global_step % every == 0)


class StepCheckpoint(ModelCheckpoint):
    """``ModelCheckpoint`` (same arguments) that saves after the validation of its step and flushes the loggers.

    A step due by ``every_n_train_steps`` is saved at the end of the validation that follows it, when one does
    (``trainer.val_check_interval`` dividing the step), else at the end of the batch as Lightning does. Before every
    save, including ``trainer.save_checkpoint`` outside this callback, the loggers write what they hold.
    """

    def __init__(self, *, every_n_train_steps: int | None = None, **kwargs: Any):
        super().__init__(every_n_train_steps=every_n_train_steps, **kwargs)
        self._every = int(every_n_train_steps or 0)
        self._due_after_validation = False

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        every = self._every
        if every and trainer.global_step % every == 0 and _validation_follows(trainer):
            self._due_after_validation = True
            return
        super().on_train_batch_end(trainer, pl_module, outputs, batch, batch_idx)

    def on_validation_end(self, trainer, pl_module) -> None:
        super().on_validation_end(trainer, pl_module)
        if self._due_after_validation:
            self._due_after_validation = False
            # the parent's step-triggered save, now that this step's rows are logged
            super().on_train_batch_end(trainer, pl_module, None, None, 0)

    def on_save_checkpoint(self, trainer, pl_module, checkpoint) -> None:
        for logger in trainer.loggers:
            logger.save()


class StopOnSigterm(Callback):
    """Stop training before the next batch once SIGTERM has arrived (a cluster's preemption notice).

    In one process Lightning only records the signal and raises at the end of the epoch, which is thousands of
    steps away with a large dataset, beyond any grace period. This raises Lightning's ``SIGTERMException`` as the
    next batch starts, when the previous one is wholly done and logged; ``slgcm-train`` then saves ``last.ckpt``
    at that step. Not as an epoch's first batch starts, though: restored from there, Lightning validated one step
    early ever after (tested); that batch is trained first, or, in an epoch of one batch, Lightning stops at the
    epoch's end itself. (Setting ``trainer.should_stop`` instead would run a validation first.) Under DDP Lightning
    already stops every rank at the next batch, so this does nothing there.
    """

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        if trainer.received_sigterm and trainer.world_size == 1 and batch_idx > 0:
            from lightning.pytorch.utilities.exceptions import SIGTERMException

            raise SIGTERMException()
