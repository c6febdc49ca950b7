"""The logging step of a resumed run, kept in step with Lightning's ``global_step``."""

from __future__ import annotations

import lightning as L

from slgcm.training.module import sync_logging_step

__all__ = ["SyncLoggingStep"]


class SyncLoggingStep(L.Callback):
    """Set Lightning's logging step from ``global_step`` as each batch starts, before any other callback logs.

    After some restores (a checkpoint saved after a validation, or as a batch started, which is where a SIGTERM
    stops) Lightning's count is one ahead, and the learning-rate monitor, which logs as the batch starts, wrote
    the first resumed row one step late. ``slgcm-train`` puts this callback first.
    """

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        sync_logging_step(trainer)
