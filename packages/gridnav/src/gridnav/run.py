"""A homing run: every condition (network × noise × outbound length × probe) of ``trials`` trials, resumable.

Each condition is written, when complete, to ``OUT/parts/KEY.parquet`` (and its first paths to
``OUT/paths/KEY.npz``) under a temporary name and renamed, so an interrupted run starts again at the first missing
condition. ``OUT/config.json`` is written first and a rerun with another config into the same folder is refused;
the whole table ``OUT/homing.parquet``, its summary and the figures are written last, from the parts.
Conditions run in worker processes (``workers``), one thread each.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from gridnav.arena import Arena
from gridnav.bundle import Bundle, lesion_masks
from gridnav.drive import Exploration, Homing
from gridnav.env import homing_envs, probe_settings
from gridnav.errors import GridnavError
from gridnav.homing import PROBES, Kit, Trial, probe_estimators, run_trial, steering_by_odometry
from gridnav.online import OnlineNetwork
from gridnav.readout import Readout, ReadoutTraining, train_readout
from gridnav.stepfile import StepMeta

__all__ = ["HomeConfig", "Condition", "conditions", "run_home", "MAX_OUTBOUND_M"]

#: The longest outbound accepted (m): 10,000 control periods at 0.1 m, 25 times the longest trained on here.
MAX_OUTBOUND_M = 1000.0


@dataclass(frozen=True)
class HomeConfig:
    """Everything that defines a homing run (recorded in ``config.json`` and the table's metadata).

    Attributes
    ----------
    env_id : str
        Gymnasium id (``module:id`` imports the registering module).
    backend : {"kinematic", "physics"}
    env_config : dict
        More fields of the environment's config (e.g. ``{"arena": {"side_m": 2.0}}``); ``backend``, ``dt_s``
        (the network's), ``n_steps`` and ``noise`` are set by the run.
    outbound_m : tuple of float
        Outbound path lengths (m).
    noise_scales : tuple of float
        Odometry noise as multiples of the environment's default standard deviations.
    trials : int
        Trials per condition.
    probes : tuple of str
        Probe conditions besides ``none`` (:data:`gridnav.homing.PROBES`), run at ``probe_outbound_m`` and
        ``probe_noise`` only.
    probe_outbound_m, probe_noise : float
    seed : int
        Seeds every trial (trial i draws from ``SeedSequence(seed, spawn_key=(i,))``: the same home, start heading,
        environment seed and exploration in every condition), the readout and the random lesion.
    workers : int
    n_paths : int
        Trials per condition whose paths are kept for the figures.
    steer_heading : {"auto", "network", "odometry"}
        What the network estimators steer by (:data:`gridnav.homing.STEER_HEADINGS`).
    """

    env_id: str
    backend: str = "kinematic"
    env_config: dict = field(default_factory=dict)
    outbound_m: tuple[float, ...] = (5.0, 10.0, 20.0, 40.0)
    noise_scales: tuple[float, ...] = (0.0, 1.0, 3.0)
    trials: int = 100
    probes: tuple[str, ...] = ()
    probe_outbound_m: float = 20.0
    probe_noise: float = 1.0
    seed: int = 0
    workers: int = 1
    n_paths: int = 3
    steer_heading: str = "auto"
    exploration: Exploration = field(default_factory=Exploration)
    homing: Homing = field(default_factory=Homing)
    readout: ReadoutTraining = field(default_factory=ReadoutTraining)


@dataclass(frozen=True)
class Condition:
    network: str
    noise_scale: float
    outbound_m: float
    probe: str

    @property
    def key(self) -> str:
        return f"{self.network}__noise{self.noise_scale:g}__out{self.outbound_m:g}__{self.probe}"


def conditions(config: HomeConfig, networks: list[str]) -> list[Condition]:
    """The conditions of a run, in the order they are written to the table."""
    out = [Condition(n, s, o, "none") for n in networks for s in config.noise_scales for o in config.outbound_m]
    out += [Condition(n, config.probe_noise, config.probe_outbound_m, p) for n in networks for p in config.probes]
    return out


def check_config(config: HomeConfig, step_m: float) -> None:
    """One-line errors for a config that cannot run (``step_m``: the robot's step, m)."""
    for name, values in (("outbound lengths", config.outbound_m), ("noise scales", config.noise_scales),
                         ("probes", config.probes)):
        if len(set(values)) != len(values):
            raise GridnavError(f"expected distinct {name}, got {', '.join(map(str, values))}")
    if any(not s >= 0 for s in (*config.noise_scales, config.probe_noise)):
        raise GridnavError(f"expected noise scales >= 0, got {config.noise_scales} and probe noise {config.probe_noise}")
    bad = [o for o in (*config.outbound_m, config.probe_outbound_m) if not (step_m <= o <= MAX_OUTBOUND_M)]
    if bad:
        raise GridnavError(f"expected outbound lengths of at least one control step ({step_m:g} m) and at most "
                           f"{MAX_OUTBOUND_M:g} m, got {', '.join(f'{b:g}' for b in bad)}")
    unknown = [p for p in config.probes if p not in PROBES or p == "none"]
    if unknown:
        raise GridnavError(f"expected probes among {', '.join(PROBES[1:])}, got {', '.join(unknown)}")
    steering_by_odometry(config.steer_heading, "egocentric")  # a one-line error for an unknown choice
    if config.trials < 1 or config.workers < 1:
        raise GridnavError(f"expected trials >= 1 and workers >= 1, got {config.trials} and {config.workers}")


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _versions() -> dict:
    from importlib.metadata import version

    import gymnasium
    import torch

    return {"gridnav": version("gridnav"), "torch": torch.__version__, "numpy": np.__version__,
            "gymnasium": gymnasium.__version__, "python": sys.version.split()[0]}


_KITS: dict[tuple[str, str, str], tuple[Kit, Arena]] = {}  # per worker process: the networks already loaded


def _kit(bundle: Bundle, out: Path, seed: int) -> tuple[Kit, Arena]:
    key = (bundle.name, str(bundle.step), str(out))
    if key not in _KITS:
        net = OnlineNetwork(bundle.step)
        untrained = OnlineNetwork(bundle.untrained) if bundle.untrained else None
        readout_file = out / "networks" / bundle.name / "readout.pt"
        readout = Readout.load(readout_file) if readout_file.is_file() else None
        masks = lesion_masks(bundle.scores, net.meta.bottleneck_size, seed=seed) if bundle.scores else {}
        _KITS[key] = (Kit(net, untrained, readout, masks), Arena.from_geometry(net.meta.geometry, net.meta.extent))
    return _KITS[key]


def _atomic(path: Path, write) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    write(tmp)
    tmp.replace(path)


def _run_condition(config: HomeConfig, bundle: Bundle, cond: Condition, out: Path) -> tuple[str, float]:
    import pyarrow as pa
    import pyarrow.parquet as pq
    import torch

    torch.set_num_threads(1)
    t0 = time.perf_counter()
    kit, arena = _kit(bundle, out, config.seed)
    settings, env, home_env = homing_envs(config.env_id, _env_config(config, kit.net.meta.dt_s), cond.noise_scale)
    wanted = probe_estimators(cond.probe)
    rows, kept = [], {}
    try:
        for i in range(config.trials):
            trial = Trial(i, config.seed, cond.outbound_m, cond.probe, wanted, settings.speed_mps,
                          kit.net.meta.dt_s, config.exploration, config.homing, copy_env=config.backend == "kinematic",
                          steer_heading=config.steer_heading)
            trial_rows, paths = run_trial(trial, kit, arena, env, home_env)
            rows += trial_rows
            if i < config.n_paths:
                kept.update({f"{i}/{k}": v for k, v in paths.items()})
    finally:
        env.close()
        home_env.close()
    meta = {"network": cond.network, "network_seed": kit.net.meta.seed, "noise_scale": cond.noise_scale,
            "backend": config.backend}
    table = pa.Table.from_pylist([{**meta, **r} for r in rows])
    def save_paths(p: Path) -> None:
        with open(p, "wb") as f:
            np.savez_compressed(f, **kept)

    _atomic(out / "paths" / f"{cond.key}.npz", save_paths)
    _atomic(out / "parts" / f"{cond.key}.parquet", lambda p: pq.write_table(table, p))
    return cond.key, time.perf_counter() - t0


def _env_config(config: HomeConfig, dt_s: float) -> dict:
    """The environment's config of a run at the network's control period ``dt_s``."""
    return {**config.env_config, "backend": config.backend, "dt_s": dt_s}


def _worker_init() -> None:
    os.environ["OMP_NUM_THREADS"] = "1"
    import torch

    torch.set_num_threads(1)


def _prepare_readouts(config: HomeConfig, bundles: list[Bundle], metas: dict[str, StepMeta], out: Path) -> dict:
    """Train (or reuse) each network's readout (``metas``: the step files' headers by name); ``{name: info}``."""
    infos = {}
    for b in bundles:
        if b.acts is None:
            continue
        path = out / "networks" / b.name / "readout.pt"
        if path.is_file():
            infos[b.name] = Readout.load(path).info
            continue
        print(f"gridnav: training the readout of {b.name} on {b.acts} ({config.readout.steps} steps)",
              file=sys.stderr)
        readout = train_readout(b.acts, metas[b.name], config.readout)
        path.parent.mkdir(parents=True, exist_ok=True)
        readout.save(path)
        infos[b.name] = readout.info
    return infos


def run_home(config: HomeConfig, bundles: list[Bundle], out: str | Path) -> Path:
    """Run every condition not yet in ``out/parts``, then write ``out/homing.parquet``; return its path."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    out = Path(out)
    names = [b.name for b in bundles]
    if len(set(names)) != len(names):
        raise GridnavError(f"expected networks with distinct names, got {names}; put them in folders of their own")
    nets, metas = {}, {}
    for b in bundles:
        net = OnlineNetwork(b.step)
        metas[b.name] = net.meta
        settings = probe_settings(config.env_id, _env_config(config, net.meta.dt_s))
        check_config(config, settings.speed_mps * settings.dt_s)
        if not np.allclose(net.meta.extent, settings.extent, atol=1e-6):
            raise GridnavError(f"expected an environment whose arena is {b.name}'s training arena "
                               f"{net.meta.extent.tolist()} m, got {settings.extent.tolist()} m in {config.env_id}")
        nets[b.name] = {"step": str(b.step), "step_sha256": _sha256(b.step), "seed": net.meta.seed,
                        "global_step": net.meta.global_step, "velocity_input": net.meta.velocity_input,
                        "untrained": str(b.untrained) if b.untrained else None,
                        "acts": str(b.acts) if b.acts else None, "scores": str(b.scores) if b.scores else None}
        if any(p.startswith("lesion") for p in config.probes) and b.scores is None:
            raise GridnavError(f"expected a score table for the lesion probes, got none for {b.name}; put "
                               "scores.parquet (gridstats score acts.h5 --out scores.parquet) in its folder, or pass "
                               "--data with a checkpoint")
        if b.acts is None:
            print(f"gridnav: {b.name} has no acts.h5: no readout for it (docs/gridnav.md, 'Inputs')", file=sys.stderr)
    record = {"config": json.loads(json.dumps(asdict(config))), "networks": nets}
    if out.exists() and not out.is_dir():
        raise GridnavError(f"expected --out to be a folder, got a file at {out}")
    cfg_path = out / "config.json"
    if cfg_path.is_file():
        old = json.loads(cfg_path.read_text())
        if _identity(old) != _identity(record):
            raise GridnavError(f"expected {out} to hold this run or none, got another run's config.json there; "
                               "use another --out, or delete the whole folder (its parts belong to that run)")
    else:
        _atomic(cfg_path, lambda p: p.write_text(json.dumps(record, indent=2, sort_keys=True)))
    readouts = _prepare_readouts(config, bundles, metas, out)
    by_name = {b.name: b for b in bundles}
    todo = [c for c in conditions(config, names) if not (out / "parts" / f"{c.key}.parquet").is_file()]
    total = len(conditions(config, names))
    done = total - len(todo)
    if done:
        print(f"gridnav: resuming, {done} of {total} conditions already in {out / 'parts'}", file=sys.stderr)
    t0 = time.perf_counter()
    if config.workers == 1:
        _worker_init()
        results = (_run_condition(config, by_name[c.network], c, out) for c in todo)
        for key, secs in results:
            done += 1
            _progress(done, total, key, secs, t0)
    else:
        with ProcessPoolExecutor(config.workers, mp_context=get_context("spawn"), initializer=_worker_init) as pool:
            futures = [pool.submit(_run_condition, config, by_name[c.network], c, out) for c in todo]
            for f in futures:
                key, secs = f.result()
                done += 1
                _progress(done, total, key, secs, t0)
    parts = [pq.read_table(out / "parts" / f"{c.key}.parquet") for c in conditions(config, names)]
    table = pa.concat_tables(parts, promote_options="default")
    meta = {**record, "readouts": readouts, "versions": _versions()}
    table = table.replace_schema_metadata({"gridnav": json.dumps(meta, sort_keys=True)})
    path = out / "homing.parquet"
    _atomic(path, lambda p: pq.write_table(table, p))
    return path


def _identity(record: dict) -> dict:
    """What must match for a rerun to resume: the config but ``workers``, the networks by content."""
    config = {"steer_heading": "auto", **{k: v for k, v in record["config"].items() if k != "workers"}}
    nets = {name: {k: n[k] for k in ("step_sha256", "seed", "global_step", "velocity_input")} | {
        k: n[k] is not None for k in ("untrained", "acts", "scores")} for name, n in record["networks"].items()}
    return {"config": config, "networks": nets}


def _progress(done: int, total: int, key: str, secs: float, t0: float) -> None:
    left = (time.perf_counter() - t0) / max(done, 1) * (total - done)
    print(f"gridnav: [{done}/{total}] {key} in {secs:.0f} s (about {left / 60:.0f} min left)", file=sys.stderr)
