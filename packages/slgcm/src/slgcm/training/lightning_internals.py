"""Every non-public part of Lightning that slgcm relies on, in one place, checked before a run starts.

Lightning has no public hook for these, so slgcm reaches past its API (why, beside each entry below). The tested
releases are those that ``pyproject.toml``'s bound admits (``lightning>=2.2,<2.7``; the tests run on the installed
one); on any other release :func:`check_lightning` says which part is gone before any training step, instead of
the resumed CSV log silently losing rows or being logged a step late.
"""

from __future__ import annotations

from typing import Any

import lightning
from lightning.pytorch.loggers import CSVLogger
from lightning.pytorch.loggers.csv_logs import ExperimentWriter

from slgcm.errors import TrainingError

__all__ = ["CLASS_MEMBERS", "TRAINER_MEMBERS", "check_lightning", "check_trainer", "logging_step_loop"]

#: (class, member, why slgcm needs it): checked on the classes, before a Trainer exists
CLASS_MEMBERS: tuple[tuple[type, str, str], ...] = (
    (ExperimentWriter, "_check_log_dir_exists",
     "called by the CSV writer's __init__ to delete metrics.csv; slgcm keeps a resumed run's earlier rows there"),
    (ExperimentWriter, "_rewrite_with_new_header",
     "rewrites metrics.csv in place when a column appears; slgcm writes it to a temporary file and renames"),
)

#: (dotted path from the Trainer, why slgcm needs it): checked on the run's Trainer
TRAINER_MEMBERS: tuple[tuple[str, str], ...] = (
    ("fit_loop.epoch_loop._batches_that_stepped",
     "Lightning's count of logged steps, one off after some restores; slgcm sets it from global_step"),
    ("log_every_n_steps", "read by the module to check the loss's finiteness only on logged steps"),
    ("received_sigterm", "set by Lightning's SIGTERM handler; slgcm stops at the next batch and saves last.ckpt"),
)

#: instance attributes of CSVLogger that ResumableCSVLogger replaces or reads (set by CSVLogger.__init__)
CSV_LOGGER_MEMBERS: tuple[str, ...] = ("_experiment", "_fs")


def _missing(what: str, why: str) -> TrainingError:
    return TrainingError(
        f"expected Lightning to have {what} ({why}), got lightning {lightning.__version__} without it; install a "
        f"release that slgcm supports: pip install 'lightning>=2.2,<2.7'"
    )


def check_lightning(tmp_dir: str = ".") -> None:
    """Raise :class:`~slgcm.errors.TrainingError` naming the first non-public Lightning member that is gone.

    ``tmp_dir`` is only given to a throw-away ``CSVLogger`` (it writes nothing until it logs).
    """
    for cls, member, why in CLASS_MEMBERS:
        if not hasattr(cls, member):
            raise _missing(f"{cls.__name__}.{member}", why)
    logger = CSVLogger(tmp_dir)
    for member in CSV_LOGGER_MEMBERS:
        if not hasattr(logger, member):
            raise _missing(f"CSVLogger().{member}", "replaced by slgcm's resumable CSV logger")


def _lookup(obj: Any, dotted: str) -> Any:
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


def check_trainer(trainer: Any) -> None:
    """Raise :class:`~slgcm.errors.TrainingError` when the run's Trainer lacks a member of :data:`TRAINER_MEMBERS`."""
    for dotted, why in TRAINER_MEMBERS:
        try:
            _lookup(trainer, dotted)
        except AttributeError:
            raise _missing(f"Trainer.{dotted}", why) from None


def logging_step_loop(trainer: Any) -> Any:
    """The loop holding Lightning's count of logged optimiser steps (``_batches_that_stepped``)."""
    loop = trainer.fit_loop.epoch_loop
    if not hasattr(loop, "_batches_that_stepped"):
        raise _missing("Trainer.fit_loop.epoch_loop._batches_that_stepped", TRAINER_MEMBERS[0][1])
    return loop
