"""The real Hydra configs compose, every preset instantiates, and the common overrides do what users expect."""

import lightning as L
import numpy as np
import pytest
import torch
from hydra.utils import instantiate

from slgcm.errors import ConfigError
from slgcm.model.cells import PlaceCells
from slgcm.model.optim import TFRMSProp
from slgcm.training.build import build_module
from slgcm.training.train import config_dir, train

PRESETS = ["smoke", "fast", "hex", "fast_hd", "fast_gaussian", "demo", "paper", "banino"]


def test_config_dir_is_the_repository_configs():
    d = config_dir()
    assert (d / "train.yaml").is_file() and (d / "experiment" / "smoke.yaml").is_file()


@pytest.mark.parametrize("preset", PRESETS)
def test_every_preset_instantiates(compose_cfg, dataset_parquet, preset):
    cfg = compose_cfg(f"experiment={preset}", f"data.root={dataset_parquet}")
    assert cfg.seed is not None
    dm = instantiate(cfg.data)
    module = build_module(cfg, dm.extent)
    trainer = instantiate(cfg.trainer, logger=False, callbacks=[instantiate(c) for c in cfg.callbacks.values()])
    assert isinstance(trainer, L.Trainer)
    opt = module.configure_optimizers()
    opt = opt["optimizer"] if isinstance(opt, dict) else opt
    assert opt.param_groups[0]["lr"] == cfg.optim.lr
    assert isinstance(module.place, PlaceCells) and module.place.extent.shape == (2, 2)


def test_banino_preset_is_deepmind_defaults_scaled_to_the_arena(compose_cfg, dataset_parquet):
    cfg = compose_cfg("experiment=banino", f"data.root={dataset_parquet}")
    dm = instantiate(cfg.data)
    module = build_module(cfg, dm.extent)
    opt = module.configure_optimizers()
    assert isinstance(opt, TFRMSProp)
    g = opt.param_groups[0]
    assert (g["lr"], g["momentum"], g["decay"], g["eps"], g["initial_ms"]) == (1e-5, 0.9, 0.9, 1e-10, 1.0)
    assert cfg.trainer.gradient_clip_val == 1e-5 and cfg.trainer.gradient_clip_algorithm == "value"
    assert cfg.data.batch_size == 10 and module.place.n_cells == 256 and module.hd.n_cells == 12
    # the fixture arena is 2 m: sigma 0.01 m in a 2.2 m box becomes 0.01 * 2 / 2.2
    assert module.place.sigma_m == pytest.approx(0.01 * 2.0 / 2.2)
    assert module.hd.kappa == 20.0 and module.net.hidden_size == 128 and module.net.bottleneck.out_features == 256
    assert module.net.bottleneck.bias is None and module.net.dropout.p == 0.5
    paper = compose_cfg("experiment=paper", f"data.root={dataset_parquet}")
    assert paper.trainer.max_epochs == 124 and paper.trainer.max_steps == -1
    assert compose_cfg("experiment=paper").data.root == "data/husky-physics-100k"  # "on the physics dataset"


def test_fast_presets_are_the_measured_recipes(compose_cfg, dataset_parquet):
    """fast: DoS targets 0.30 m per 6.4 m, place loss only, no dropout; fast_gaussian: the earlier Gaussian recipe
    (docs/slgcm.md, docs/results.md). The fixture arena is 2 m, so the widths scale by 2 / 2.2."""
    fast = build_module(compose_cfg("experiment=fast", f"data.root={dataset_parquet}"), [[-1, 1], [-1, 1]])
    assert fast.place.targets == "dos" and fast.place.n_cells == 512 and fast.place.surround_scale == 2.0
    assert fast.place.sigma_m == pytest.approx(0.30 / 6.4 * 2.0)
    assert (fast.hd_loss_weight, fast.pc_loss_weight, fast.net.dropout.p) == (0.0, 1.0, 0.0)
    assert fast.net.bottleneck_activation == "none" and fast.hd.n_cells == 12
    cfg = compose_cfg("experiment=fast", f"data.root={dataset_parquet}")
    assert (cfg.data.batch_size, cfg.optim.lr, cfg.trainer.max_steps, cfg.trainer.gradient_clip_val) == (
        10, 1e-3, 20000, 1e-3)
    gauss = build_module(compose_cfg("experiment=fast_gaussian", f"data.root={dataset_parquet}"), [[-1, 1], [-1, 1]])
    assert gauss.place.targets == "softmax" and gauss.place.n_cells == 256
    assert gauss.place.sigma_m == pytest.approx(0.01 * 2.0 / 2.2)
    assert (gauss.hd_loss_weight, gauss.net.dropout.p) == (1.0, 0.5)
    # hex: fast on 20-step windows, 50 per batch; nothing else differs. The demo trains hex for a fixed step count
    hex_cfg = compose_cfg("experiment=hex", f"data.root={dataset_parquet}")
    assert (hex_cfg.data.window_steps, hex_cfg.data.batch_size, hex_cfg.data.velocity_input) == (20, 50, "egocentric")
    demo = compose_cfg("experiment=demo", f"data.root={dataset_parquet}")
    assert (demo.trainer.max_steps, demo.data.window_steps, demo.data.batch_size) == (6000, 20, 50)
    hex_cfg.data.window_steps, hex_cfg.data.batch_size = None, 10
    assert hex_cfg == cfg
    for c in (demo,):
        c.data.window_steps, c.data.batch_size = None, 10
        c.trainer.max_steps, c.trainer.max_time, c.callbacks.activation_snapshots.every_n_steps = 20000, None, 5000
    assert demo == cfg
    # fast_hd: fast, then the head-direction loss at 0.01 from step 20k to 30k; nothing else differs
    hd_cfg = compose_cfg("experiment=fast_hd", f"data.root={dataset_parquet}")
    hd_module = build_module(hd_cfg, [[-1, 1], [-1, 1]])
    assert (hd_module.hd_loss_weight, hd_module.hd_loss_start_step, hd_cfg.trainer.max_steps) == (0.01, 20000, 30000)
    for c in (cfg, hd_cfg):
        c.model.hd_loss_weight, c.model.hd_loss_start_step, c.trainer.max_steps = 0, 0, 0
    assert hd_cfg == cfg


def test_common_overrides(compose_cfg, dataset_parquet):
    cfg = compose_cfg(f"data.root={dataset_parquet}", "optim.lr=0.02", "trainer.max_steps=7", "seed=0",
                      "trainer.accelerator=cpu", "optim=rmsprop_tf", "cells=dos", "scheduler=cosine")
    assert cfg.optim.lr == 0.02 and cfg.trainer.max_steps == 7 and cfg.seed == 0 and cfg.data.seed == 0
    assert cfg.cells.place.seed == 0 and cfg.cells.place.targets == "dos"
    module = build_module(cfg, [[-1, 1], [-1, 1]])
    conf = module.configure_optimizers()
    assert conf["lr_scheduler"]["scheduler"].T_max == 7 and conf["optimizer"].param_groups[0]["lr"] == 0.02


def test_seed_none_is_refused(compose_cfg, dataset_parquet):
    cfg = compose_cfg("experiment=smoke", f"data.root={dataset_parquet}", "seed=null")
    with pytest.raises(ConfigError, match="seed"):
        train(cfg)


def test_input_noise_only_in_training(compose_cfg, dataset_parquet):
    import torch

    cfg = compose_cfg("experiment=smoke", f"data.root={dataset_parquet}", "model.input_noise_std=[0.1,0.0,0.0]",
                      "model.net.dropout=0.0")
    dm = instantiate(cfg.data)
    module = build_module(cfg, dm.extent)
    batch = next(iter(dm.train_dataloader()))
    module.eval()
    clean = module(batch).pc_logits
    assert torch.equal(clean, module(batch).pc_logits)
    module.train()
    noisy = module(batch).pc_logits
    assert not torch.allclose(noisy, clean)
    # noise on the speed channel only: a zero-std module is exactly clean in training mode too
    module.input_noise_std.zero_()
    assert torch.equal(module(batch).pc_logits, clean)


def test_cosine_schedule_needs_a_step_budget(compose_cfg, dataset_parquet):
    """experiment=paper is epoch-based (max_steps -1): scheduler=cosine would get T_max = -1 unless told."""
    cfg = compose_cfg("experiment=smoke", f"data.root={dataset_parquet}", "scheduler=cosine", "trainer.max_steps=-1",
                      "trainer.max_epochs=1")
    with pytest.raises(ConfigError, match="T_max"):
        train(cfg)


@pytest.mark.parametrize("preset", ["fast", "fast_hd", "demo"])
def test_fast_sigma_given_at_6_4_m_gives_the_targets_of_the_old_per_2_2_m_value(compose_cfg, dataset_parquet, preset):
    """`fast` once gave σ as 0.103125 per 2.2 m (= 0.30 m at 6.4 m); given as 0.30 per 6.4 m, the 6.4 m arena's
    place cells, their centres and their targets are the same bytes."""
    cfg = compose_cfg(f"experiment={preset}", f"data.root={dataset_parquet}")
    assert (cfg.cells.place.sigma_m, cfg.cells.place.sigma_ref_side_m) == (0.30, 6.4)
    extent = [[-3.2, 3.2], [-3.2, 3.2]]
    new = build_module(cfg, extent).place
    cfg.cells.place.sigma_m, cfg.cells.place.sigma_ref_side_m = 0.103125, 2.2
    old = build_module(cfg, extent).place
    assert new.sigma_m == old.sigma_m == 0.3
    assert torch.equal(new.centres, old.centres)
    pos = torch.as_tensor(np.random.default_rng(0).uniform(-3.2, 3.2, (500, 2)), dtype=torch.float32)
    assert new.code(pos).numpy().tobytes() == old.code(pos).numpy().tobytes()


def test_the_preset_table_in_the_docs_lists_every_option_each_preset_sets():
    """docs/slgcm.md's table is what scripts/preset_options.py reads from configs/experiment/, row for row."""
    import importlib.util

    path = config_dir().parent / "scripts" / "preset_options.py"
    spec = importlib.util.spec_from_file_location("preset_options", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.documented() == mod.table()
    rows = [r.split(" | ") for r in mod.table().splitlines()[2:]]
    # an independent count: every leaf key and every group override of every preset file appears once
    import yaml

    def leaves(node):
        return sum(leaves(v) for v in node.values()) if isinstance(node, dict) else 1

    want = 0
    for f in sorted((config_dir() / "experiment").glob("*.yaml")):
        raw = yaml.safe_load(f.read_text())
        want += sum(1 for d in raw.pop("defaults", []) if isinstance(d, dict)) + leaves(raw)
    assert len(rows) == want
    assert ["| ", "", "`cells.place.sigma_m`", "`0.3` |"] in rows  # fast's σ, 0.30 m in the 6.4 m arena


LEVERS = sorted(p.stem for p in (config_dir() / "lever").glob("*.yaml"))


@pytest.mark.parametrize("lever", LEVERS)
def test_every_lever_composes_on_fast_and_changes_what_it_says(compose_cfg, dataset_parquet, lever):
    """Each lever of the search (configs/lever/) builds on fast; `fast` changes nothing, the others something."""
    from omegaconf import OmegaConf

    base = compose_cfg("experiment=fast", f"data.root={dataset_parquet}")
    cfg = compose_cfg("experiment=fast", f"lever={lever}", f"data.root={dataset_parquet}")
    dm = instantiate(cfg.data)
    module = build_module(cfg, dm.extent)
    assert module.net.bottleneck.out_features == cfg.model.net.bottleneck_size
    changed = OmegaConf.to_container(base, resolve=True) != OmegaConf.to_container(cfg, resolve=True)
    assert changed == (lever != "fast")
    if "windows" in lever or lever == "reference":
        assert cfg.data.window_steps == 20
    if lever.startswith("sigma_"):
        sigma = int(lever[-3:]) / 100
        # about 1.5 place-cell centres per sigma^2 over the 6.4 m arena
        assert cfg.cells.place.sigma_m == sigma and abs(cfg.cells.place.n_cells * sigma**2 / 6.4**2 - 1.5) < 0.01


def test_the_search_sweeps_every_lever_once_on_equal_wall_time(compose_cfg, dataset_parquet):
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        cfg = compose("train", overrides=["hparams_search=hex", "experiment=fast"], return_hydra_config=True)
    GlobalHydra.instance().clear()
    swept = cfg.hydra.sweeper.params.lever.split(",")
    assert sorted(swept) == LEVERS and len(swept) == len(set(swept))
    assert cfg.trainer.max_time == "00:00:08:00" and cfg.hydra.launcher._target_.endswith("JoblibLauncher")
