"""The public API of slgcm, and checkpoints written before its modules moved into floors."""

import importlib
from pathlib import Path

import numpy as np
import torch

import slgcm
from slgcm.training.build import MOVED_TARGETS, current_targets

GOLDEN = Path(__file__).resolve().parents[1] / "golden"

WHERE = {
    "GridCellNet": "slgcm.model.network", "PlaceCells": "slgcm.model.cells",
    "HeadDirectionCells": "slgcm.model.cells", "read_manifest": "slgcm.data.manifest",
    "Manifest": "slgcm.data.manifest", "TrajectoryDataModule": "slgcm.data.datamodule",
    "GridCellModule": "slgcm.training.module", "train": "slgcm.training.train",
    "load_checkpoint": "slgcm.training.build", "Loaded": "slgcm.training.build",
    "export_activations": "slgcm.outputs.export", "evaluate": "slgcm.outputs.evaluate",
    "EvalResult": "slgcm.outputs.evaluate",
}


def test_every_public_name_is_the_object_of_its_module():
    names = [n for n in slgcm.__all__ if n != "__version__"]
    errors = [n for n in names if n.endswith("Error")]
    assert sorted(set(names) - set(errors)) == sorted(WHERE)
    for name, module in WHERE.items():
        assert getattr(slgcm, name) is getattr(importlib.import_module(module), name), name
    for name in errors:
        assert issubclass(getattr(slgcm, name), Exception) and getattr(slgcm, name).__module__ == "slgcm.errors"


def test_every_moved_target_names_a_class_that_exists():
    for old, new in MOVED_TARGETS.items():
        module, _, cls = new.rpartition(".")
        assert isinstance(getattr(importlib.import_module(module), cls), type), new
        assert old.rsplit(".", 1)[1] == cls  # moved, not renamed
    stored = {"model": {"net": {"_target_": "slgcm.model.GridCellNet", "n": [{"_target_": "slgcm.optim.TFRMSProp"}]}},
              "optim": {"_target_": "torch.optim.Adam"}, "note": "_target_"}
    assert current_targets(stored) == {
        "model": {"net": {"_target_": "slgcm.model.network.GridCellNet",
                          "n": [{"_target_": "slgcm.model.optim.TFRMSProp"}]}},
        "optim": {"_target_": "torch.optim.Adam"}, "note": "_target_"}


def test_a_checkpoint_written_before_the_move_loads_and_runs():
    path = GOLDEN / "smoke-before-the-move.ckpt"
    ckpt = torch.load(path, map_location="cpu", weights_only=False)
    assert ckpt["slgcm"]["config"]["model"]["net"]["_target_"] == "slgcm.model.GridCellNet"  # the old name
    loaded = slgcm.load_checkpoint(path)
    assert isinstance(loaded.net, slgcm.GridCellNet) and loaded.global_step == 20
    for prefix, mod in (("net.", loaded.net), ("place.", loaded.place), ("hd.", loaded.hd)):
        for k, v in mod.state_dict().items():
            assert torch.equal(v, ckpt["state_dict"][prefix + k]), prefix + k
    # the rebuilt network runs: 2 trajectories of 5 steps through the LSTM, finite (B, T, units) activations
    rng = np.random.default_rng(0)
    vel = torch.as_tensor(rng.normal(size=(2, 5, 3)), dtype=torch.float32)
    pos0 = torch.zeros(2, 2)
    feats = loaded.net.features(vel, loaded.place.code(pos0), loaded.hd.code(torch.zeros(2)))
    assert feats.readout_input.shape == (2, 5, loaded.net.bottleneck.out_features)
    assert torch.isfinite(feats.readout_input).all()


def test_the_export_and_eval_tools_never_import_lightning():
    """slgcm-export and slgcm-eval load a checkpoint and run plain torch: importing Lightning took three times as
    long as torch on the 2-core hosts, so their code paths (and the package's names) are loaded without it."""
    import subprocess
    import sys

    code = ("import sys, slgcm, slgcm.outputs.cli, slgcm.outputs.export, slgcm.outputs.evaluate, slgcm.outputs.curves\n"
            "slgcm.read_manifest, slgcm.PlaceCells, slgcm.export_activations, slgcm.load_checkpoint\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('lightning', 'pytorch_lightning')))\n"
            "slgcm.GridCellModule\n"
            "print('lightning' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split("\n")
    assert out[0] == "[]" and out[1] == "True"
