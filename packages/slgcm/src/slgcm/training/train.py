"""``slgcm-train``: the Hydra application that trains the grid-cell network with Lightning.

Configs are found in this order: ``$SLGCM_CONFIG_DIR``; ``configs/`` next to the installed package (a wheel ships
a copy as ``slgcm/configs``); the repository's ``configs/`` for an editable install. Hydra's own
``--config-dir DIR`` adds a directory of user presets on top.
"""

from __future__ import annotations

import contextlib
import os
import sys
from pathlib import Path
from typing import Any, cast

import hydra
from omegaconf import DictConfig, OmegaConf

from slgcm.errors import ConfigError, SlgcmError, one_line
from slgcm.exits import error_line

__all__ = ["config_dir", "train", "main"]


def config_dir() -> Path:
    """Directory holding ``train.yaml`` (see the module docstring for the search order)."""
    env = os.environ.get("SLGCM_CONFIG_DIR")
    candidates = [Path(env)] if env else []
    here = Path(__file__).resolve().parents[1]  # the slgcm package folder
    candidates.append(here / "configs")
    candidates += [p / "configs" for p in here.parents]
    for c in candidates:
        if (c / "train.yaml").is_file():
            return c
    raise ConfigError(
        f"expected configs/train.yaml next to slgcm or in a parent directory, got none above {here}; "
        "set SLGCM_CONFIG_DIR to the repository's configs/ folder"
    )


def _slgcm_cause(exc: BaseException | None) -> SlgcmError | None:
    while exc is not None:
        if isinstance(exc, SlgcmError):
            return exc
        exc = exc.__cause__ or exc.__context__
    return None


def _single_console_log() -> None:
    """Drop the console handler that ``import lightning`` installs when Hydra already logs to the console.

    That handler plus propagation to Hydra's root handlers printed every Lightning message twice.
    """
    import logging

    if logging.getLogger().handlers:
        lg = logging.getLogger("lightning")
        for h in list(lg.handlers):
            if type(h) is logging.StreamHandler:
                lg.removeHandler(h)


def _silence_known_third_party_warnings() -> None:
    """Hide the one warning every run printed that no user can act on.

    Lightning 2.6 still builds torch's ``LeafSpec``, which torch 2.13 deprecates with a FutureWarning on first use
    (a message about Lightning's internals, printed in the middle of every training log). Only that message is
    silenced; every other warning still shows.
    """
    import warnings

    warnings.filterwarnings("ignore", message=r"`isinstance\(treespec, LeafSpec\)` is deprecated",
                            category=FutureWarning)


def _check_checkpoint(path) -> int:
    """``ckpt_path`` must name a checkpoint written by slgcm-train (checked before any training work); returns
    its ``global_step``."""
    from slgcm.training.build import load_checkpoint

    p = Path(path)
    if not p.exists():
        raise ConfigError(f"expected ckpt_path to be a checkpoint file, got {str(path)!r} which does not exist")
    if not p.is_file():
        raise ConfigError(f"expected ckpt_path to be a checkpoint file, got {str(path)!r} which is a folder")
    return load_checkpoint(path).global_step  # raises CheckpointError for anything else


def _check_bounded(trainer_cfg) -> None:
    """Refuse a run that nothing stops: ``max_steps=-1`` with no ``max_epochs`` or ``max_time`` ran until the disk
    was full (2 GB of checkpoints in 10 minutes with ``save_top_k=-1``)."""
    steps, epochs, wall = (trainer_cfg.get(k) for k in ("max_steps", "max_epochs", "max_time"))
    bounded = ((isinstance(steps, int) and steps >= 0) or (isinstance(epochs, int) and epochs >= 0)
               or bool(wall))
    if not bounded:
        raise ConfigError(f"expected a bound on training, got trainer.max_steps={steps}, trainer.max_epochs={epochs} "
                          f"and trainer.max_time={wall}; set one of them (e.g. trainer.max_steps=100000 or "
                          "trainer.max_time=00:02:00:00)")


def _resolve_precision(cfg: DictConfig) -> str | None:
    """Apply :func:`slgcm.training.precision.resolve_precision` to ``cfg.trainer.precision``; return the fallback note."""
    from slgcm.training.precision import resolve_precision

    asked = cfg.trainer.get("precision")
    precision, warning = resolve_precision(asked, cfg.trainer.get("accelerator"))
    if warning is None:
        return None
    if os.environ.get("LOCAL_RANK", "0") == "0":  # DDP ranks rerun this; one line is enough
        print(f"slgcm-train: warning: {warning}", file=sys.stderr)
    cfg.trainer.precision = precision
    return f"{asked} -> {precision}: no bf16 LSTM kernels on this CPU"


def _check_optimiser(module) -> None:
    """Build the optimiser and schedule once now, so that bad ``optim.*``/``scheduler.*`` values are config errors.

    Lightning would build them inside ``fit``, where torch's ValueError (e.g. "Invalid learning rate") surfaced as
    a traceback. The objects are thrown away; Lightning builds its own.
    """
    try:
        conf = module.configure_optimizers()
    except (ValueError, TypeError, KeyError) as exc:
        raise ConfigError(f"could not build the optimiser or schedule from the config: {exc}") from None
    sched = conf["lr_scheduler"]["scheduler"] if isinstance(conf, dict) else None
    if sched is not None and getattr(sched, "T_max", 1) < 1:
        # scheduler=cosine takes T_max from trainer.max_steps, which is -1 in epoch-based runs (experiment=paper)
        raise ConfigError(f"expected scheduler.T_max >= 1 optimiser steps, got {sched.T_max}; with "
                          "trainer.max_steps=-1 set scheduler.T_max=... explicitly")
    del conf


def train(cfg: DictConfig) -> float | None:
    """Train one run described by a composed config; return ``cfg.optimized_metric`` for sweepers.

    The resolved config (with every seed) is stored in each checkpoint and written to the Hydra run directory
    (``.hydra/config.yaml``); ``ckpt_path=...`` resumes a run where it stopped.
    """
    import lightning as L
    import torch
    from hydra.utils import instantiate

    from slgcm.data.inputs import input_size
    from slgcm.data.speeds import speed_profile
    from slgcm.training.build import build_module
    from slgcm.training.callbacks import SyncLoggingStep
    from slgcm.training.checkpointing import AtomicCheckpointIO, StopOnSigterm
    from slgcm.training.lightning_internals import check_lightning, check_trainer
    from slgcm.training.loggers import ResumableCSVLogger
    from slgcm.training.module import sync_logging_step
    from slgcm.training.runtime import tune_process

    # before any tensor work, so that torch's worker threads inherit the flush-to-zero mode (slgcm.training.runtime)
    tune_process(flush_denormal=bool(cfg.get("flush_denormal", True)))
    seed = cfg.get("seed")
    if seed is None or isinstance(seed, bool) or not isinstance(seed, int):
        raise ConfigError(f"expected an integer seed, got {seed!r}; set seed=... (0 is fine)")
    _check_bounded(cfg.trainer)
    check_lightning()
    resume_step = _check_checkpoint(cfg.ckpt_path) if cfg.get("ckpt_path") else 0
    precision_note = _resolve_precision(cfg)
    _single_console_log()
    _silence_known_third_party_warnings()
    L.seed_everything(int(cfg.seed), workers=True, verbose=False)
    run_config = cast(dict[str, Any], OmegaConf.to_container(cfg, resolve=True))
    if precision_note:
        run_config["precision_fallback"] = precision_note
    datamodule = instantiate(cfg.data)
    m = datamodule.manifest
    # Provenance of the data, so that export and eval know the trained sequence length and arena.
    run_config["dataset"] = {"root": str(m.root), "name": m.raw.get("name"), "T": m.T, "dt": m.dt,
                             "dataset_version": m.raw.get("dataset_version"), "extent": m.extent.tolist(),
                             # the training speeds (a sample), so that export and eval can tell data far outside them
                             "speeds": speed_profile(m, datamodule.train_split, datamodule.velocity_field,
                                                     verify=datamodule.verify)}
    # the network's input size follows data.velocity_input (training/build.py); the stored config says what was built
    run_config["model"]["net"]["input_size"] = input_size(datamodule.velocity_input)
    geometry = m.geometry.to_json() if m.geometry is not None else None
    module = build_module(cfg, datamodule.extent, run_config=run_config, geometry=geometry)
    _check_optimiser(module)
    callbacks = [instantiate(c) for c in (cfg.get("callbacks") or {}).values() if c]
    loggers = [instantiate(c) for c in (cfg.get("logger") or {}).values() if c]
    if not loggers:
        # Lightning refuses a learning-rate monitor without a logger; logger=none must still train.
        callbacks = [c for c in callbacks if not isinstance(c, L.pytorch.callbacks.LearningRateMonitor)]
    csv_logs = [lg for lg in loggers if isinstance(lg, ResumableCSVLogger)]
    for lg in csv_logs:
        lg.keep_steps_before = resume_step  # a resumed run keeps the rows logged before its checkpoint
    max_steps = cfg.trainer.get("max_steps")
    if cfg.get("ckpt_path") and isinstance(max_steps, int) and 0 <= max_steps <= resume_step:
        done = _finished_run(cfg, resume_step, csv_logs)
        if done is not None:
            return done[0]
    trainer = instantiate(cfg.trainer, callbacks=[SyncLoggingStep(), *callbacks, StopOnSigterm()],
                          logger=loggers or False,
                          plugins=[AtomicCheckpointIO()])
    check_trainer(trainer)
    for lg in loggers:
        lg.log_hyperparams(run_config)
    torch.set_float32_matmul_precision("high")
    ckpt_cb = trainer.checkpoint_callback
    last = Path(ckpt_cb.dirpath) / "last.ckpt" if ckpt_cb is not None and ckpt_cb.dirpath else None
    with _reported_interruptions(trainer, last):
        trainer.fit(module, datamodule=datamodule, ckpt_path=cfg.get("ckpt_path"))
    trained = trainer.global_step != resume_step or not cfg.get("ckpt_path")
    if trained and last is not None:
        # ModelCheckpoint only saves at its own intervals; a run that stops between them must still be resumable.
        trainer.save_checkpoint(last)
    if not trained:
        # A rerun with nothing left to train (stopped by max_epochs or max_time, or resumed from the checkpoint of
        # the final validation): Lightning's restore leaves its logging count one short there, and the evaluation
        # of the earlier run is in the log already unless that run was stopped before it.
        sync_logging_step(trainer)
    missing, row = _final_validation_logged(trainer.global_step, csv_logs)
    if _validates_after_fit(cfg) and (trained or missing):
        with _reported_interruptions(trainer, None):
            trainer.validate(module, datamodule=datamodule, verbose=False)
        row = None
    metric = trainer.callback_metrics.get(cfg.get("optimized_metric"))
    if metric is None and row:
        return _metric(row, cfg)
    return None if metric is None else float(metric)


def _validates_after_fit(cfg: DictConfig) -> bool:
    return bool(cfg.get("validate_after_fit") and cfg.trainer.get("limit_val_batches"))


def _final_validation_logged(step: int, csv_logs) -> tuple[bool, dict | None]:
    """Whether some CSV log lacks a validation row at ``step`` (``validate_after_fit``'s), and the first log's."""
    from slgcm.training.loggers import logged_row

    rows = [logged_row(lg.metrics_path, step, "val/") for lg in csv_logs]
    return not all(rows), (rows[0] if rows else None)


@contextlib.contextmanager
def _reported_interruptions(trainer, last: Path | None):
    """SIGTERM and Ctrl-C during ``trainer.fit`` or ``validate``: one line, status 143 or 130, never status 0.

    SIGTERM (a cluster's preemption) stops training at the end of the current batch (:class:`StopOnSigterm`);
    ``last`` is then saved at that step, so the resumed run loses nothing. Ctrl-C stops wherever it lands; the run
    resumes from the last checkpoint written before it. Lightning's own exits were status 0 after SIGTERM and 1
    after Ctrl-C, without a word.
    """
    from lightning.pytorch.utilities.exceptions import SIGTERMException

    try:
        yield
    except SystemExit as exc:
        sigterm = isinstance(exc, SIGTERMException) or bool(trainer.received_sigterm)
        if not (sigterm or trainer.interrupted):
            raise
        hint = ""
        if sigterm and last is not None and trainer.world_size == 1:
            # (under DDP the ranks' process group is gone by now: the last periodic checkpoint stands)
            with contextlib.suppress(Exception):
                trainer.save_checkpoint(last)
        if last is not None and last.is_file():
            hint = f"; resume with ckpt_path={last}"
        name = "SIGTERM" if sigterm else "SIGINT"
        print(f"slgcm-train: interrupted by {name} at step {trainer.global_step}{hint}", file=sys.stderr)
        sys.exit(143 if sigterm else 130)


def _metric(row: dict, cfg: DictConfig) -> float | None:
    value = row.get(cfg.get("optimized_metric") or "")
    try:
        return float(value) if value not in (None, "") else None
    except ValueError:
        return None


def _finished_run(cfg: DictConfig, step: int, csv_logs) -> tuple[float | None] | None:
    """A rerun of a run that already reached ``trainer.max_steps``: nothing to train, nothing to write.

    Returns ``(metric,)`` (the logged ``optimized_metric`` of its final validation, or None) when there is nothing
    left to do, or ``None`` when the final validation is still missing from the log (the earlier run was stopped
    between its last checkpoint and that validation), which the caller then runs.
    """
    row = None
    if _validates_after_fit(cfg):
        missing, row = _final_validation_logged(step, csv_logs)
        if missing:
            return None
    print(f"slgcm-train: the run in {cfg.ckpt_path} finished at step {step} (trainer.max_steps="
          f"{cfg.trainer.max_steps}); nothing to do. Raise trainer.max_steps to train further.", file=sys.stderr)
    return (_metric(row, cfg) if row else None,)


def _task(cfg: DictConfig) -> float | None:
    try:
        return train(cfg)
    except KeyboardInterrupt:  # before or between Lightning's own handling
        print("slgcm-train: interrupted by SIGINT; rerun with ckpt_path=RUN/checkpoints/last.ckpt to resume",
              file=sys.stderr)
        sys.exit(130)
    except Exception as exc:
        from hydra.errors import InstantiationException

        cause: SlgcmError | str | None = _slgcm_cause(exc)
        if cause is None and isinstance(exc, InstantiationException):
            # e.g. trainer.accelerator=gpu on a machine without one: the message is the useful part.
            root = exc.__cause__ or exc
            cause = f"could not build the run from the config: {type(root).__name__}: {root}"
        if isinstance(cause, str):
            message, code = one_line(cause), 2
        elif cause is not None or isinstance(exc, OSError):
            run_dir = None
            with contextlib.suppress(Exception):  # the run's folder names the disk of a write without a file name
                run_dir = OmegaConf.select(cfg, "paths.output_dir")
            message, code = error_line(cause or exc, run_dir)
        else:
            raise
        print(f"slgcm-train: error: {message}", file=sys.stderr)
        sys.exit(code)


def _one_line(exc: BaseException) -> str:
    """Hydra's composition error (several lines: a message, option lists, the config search path) as one line."""
    parts, lines = [], str(exc).splitlines()
    i = 0
    while i < len(lines):
        line = lines[i].strip()
        if line.startswith("Config search path"):
            break
        if line.startswith("Available options in"):
            options = []
            while i + 1 < len(lines) and lines[i + 1].startswith("\t"):
                i += 1
                options.append(lines[i].strip())
            line = f"{line} {', '.join(options)}"
        if line:
            parts.append(line.rstrip("."))
        i += 1
    cause = str(exc.__cause__ or "").strip().splitlines()
    return "; ".join(parts) + (f" ({cause[0]})" if cause else "")


def _check_overrides(path: Path, overrides: list[str]) -> None:
    """Compose the config once before Hydra does, so that a bad override (an unknown key or preset, a syntax error)
    is one error line; Hydra's own report of it takes several. Nothing is instantiated."""
    from hydra import compose, initialize_config_dir
    from hydra.errors import HydraException
    from omegaconf.errors import ConfigAttributeError, ConfigKeyError, OmegaConfBaseException

    try:
        with initialize_config_dir(config_dir=str(path), version_base="1.3", job_name="slgcm-train"):
            compose("train", overrides=overrides)
    except (HydraException, OmegaConfBaseException) as exc:
        unknown_key = isinstance(exc.__cause__, (ConfigKeyError, ConfigAttributeError))
        hint = "; `slgcm-train --cfg job` prints every key" if unknown_key else ""
        raise ConfigError(_one_line(exc) + hint) from None


def main() -> None:
    """Console entry point (``slgcm-train [overrides] [-m]``)."""
    args = sys.argv[1:]
    try:
        path = config_dir()
        # Overrides alone (no Hydra flag such as -m, --cfg or --config-dir, which change what is composed) are
        # checked first; everything else is left to Hydra.
        if args and not any(a.startswith("-") for a in args):
            _check_overrides(path, args)
    except SlgcmError as exc:
        print(f"slgcm-train: error: {exc}", file=sys.stderr)
        sys.exit(2)
    hydra.main(version_base="1.3", config_path=str(path), config_name="train")(_task)()


if __name__ == "__main__":
    main()
