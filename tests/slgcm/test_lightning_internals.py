"""The non-public parts of Lightning that slgcm relies on: present in the installed release, and named when gone."""

import re
from types import SimpleNamespace

import lightning
import pytest
from lightning.pytorch.loggers.csv_logs import ExperimentWriter
from packaging.version import Version

from slgcm.errors import TrainingError
from slgcm.training.lightning_internals import (
    CLASS_MEMBERS,
    TRAINER_MEMBERS,
    check_lightning,
    check_trainer,
    logging_step_loop,
)
from slgcm.training.train import train


def _pyproject_bound():
    import tomllib
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "packages/slgcm/pyproject.toml").read_text()
    deps = tomllib.loads(text)["project"]["dependencies"]
    return next(d for d in deps if d.startswith("lightning"))


def _delete(monkeypatch, cls, member):
    """Remove ``member`` from the class of ``cls``'s MRO that defines it (Lightning's writer inherits it)."""
    owner = next(c for c in cls.__mro__ if member in vars(c))
    monkeypatch.delattr(owner, member)
    assert not hasattr(cls, member)


def test_the_installed_lightning_is_inside_the_declared_bound_and_has_every_member(tmp_path):
    bound = _pyproject_bound()
    assert bound == "lightning>=2.2,<2.7"
    assert Version("2.2") <= Version(lightning.__version__) < Version("2.7")
    check_lightning(str(tmp_path))
    trainer = lightning.Trainer(logger=False, enable_checkpointing=False, enable_progress_bar=False,
                                enable_model_summary=False, default_root_dir=tmp_path)
    check_trainer(trainer)
    assert logging_step_loop(trainer)._batches_that_stepped == 0
    assert not list(tmp_path.iterdir())  # the checks wrote nothing


@pytest.mark.parametrize(("cls", "member"), [(c, m) for c, m, _ in CLASS_MEMBERS])
def test_a_class_member_that_is_gone_is_named(monkeypatch, tmp_path, cls, member):
    _delete(monkeypatch, cls, member)
    with pytest.raises(TrainingError, match=rf"{cls.__name__}\.{member} .*lightning {lightning.__version__} "
                                            r"without it; install .*'lightning>=2.2,<2.7'"):
        check_lightning(str(tmp_path))


@pytest.mark.parametrize("dotted", [d for d, _ in TRAINER_MEMBERS])
def test_a_trainer_member_that_is_gone_is_named(dotted):
    full = {"fit_loop": SimpleNamespace(epoch_loop=SimpleNamespace(_batches_that_stepped=0)),
            "log_every_n_steps": 50, "received_sigterm": False}
    head, _, rest = dotted.partition(".")
    if rest:  # drop the last attribute of the nested path
        full["fit_loop"] = SimpleNamespace(epoch_loop=SimpleNamespace())
    else:
        del full[head]
    with pytest.raises(TrainingError, match=re.escape(f"Trainer.{dotted} ")):
        check_trainer(SimpleNamespace(**full))
    full_trainer = SimpleNamespace(fit_loop=SimpleNamespace(epoch_loop=SimpleNamespace(_batches_that_stepped=0)),
                                   log_every_n_steps=50, received_sigterm=False)
    check_trainer(full_trainer)  # the same object with every member passes


def test_slgcm_train_refuses_before_any_step_when_a_member_is_gone(compose_cfg, dataset_parquet, tmp_path,
                                                                    monkeypatch):
    _delete(monkeypatch, ExperimentWriter, "_check_log_dir_exists")
    cfg = compose_cfg("experiment=smoke", f"data.root={dataset_parquet}", f"paths.output_dir={tmp_path / 'run'}",
                      "callbacks.activation_snapshots.every_n_steps=null")
    with pytest.raises(TrainingError, match=r"ExperimentWriter\._check_log_dir_exists"):
        train(cfg)
    assert not (tmp_path / "run" / "checkpoints").exists()
