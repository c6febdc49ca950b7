"""Run a trained network over a split and write what it computes (the file gridstats reads; docs/activations.md)."""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import json
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from slgcm.data.inputs import apply_velocity_input, check_window_steps, tile_windows
from slgcm.data.manifest import Manifest, read_manifest
from slgcm.data.shards import iter_shard_blocks
from slgcm.data.speeds import speed_warning, step_speeds
from slgcm.errors import ConfigError, DataWarning
from slgcm.model.cells import HeadDirectionCells, PlaceCells
from slgcm.model.geometry import Geometry
from slgcm.model.network import GridCellNet
from slgcm.model.softmax import softmax
from slgcm.outputs.writers import open_writer
from slgcm.training.build import Loaded, load_checkpoint

__all__ = ["EXPORT_FIELDS", "run_network", "iter_split", "export_activations", "export_shapes", "export_meta",
           "check_compatible", "check_data", "DataCheck", "training_area", "OUTSIDE_TOLERANCE_M",
           "mixture_weights", "target_mixture", "untrained"]

#: Dataset fields an export reads.
EXPORT_FIELDS = ("traj_id", "init_pos", "init_hd", "ego_vel", "target_pos", "target_hd")


@torch.no_grad()
def run_network(net: GridCellNet, place: PlaceCells, hd: HeadDirectionCells, block: dict[str, np.ndarray],
                decode_k: int = 3, *, lstm_cell: bool = False) -> dict[str, np.ndarray]:
    """Outputs of the network with dropout off for a block of n trajectories of T steps.

    Returns
    -------
    dict of str to numpy.ndarray
        ``activations`` (n, T, bottleneck) linear layer, ``lstm`` (n, T, hidden), ``positions`` (n, T, 2) m and
        ``headings`` (n, T) rad (true, after each step), ``decoded_positions`` (n, T, 2) m, ``decoded_headings``
        (n, T) rad, ``init_positions`` (n, 2), ``init_headings`` (n,), ``traj_id`` (n,); with ``lstm_cell``
        also ``lstm_cell`` (n, T, hidden), the LSTM's cell state c_t (:meth:`GridCellNet.cell_states`).

    The block's ``ego_vel`` (n, T, 3) is first turned into the input the network was trained on, its
    ``velocity_input`` (set from the run config's ``data.velocity_input`` by :func:`slgcm.training.build.build_parts`;
    ``egocentric``, the block as it is, for networks built without it): :func:`slgcm.data.inputs.velocity_inputs`.
    """
    block = apply_velocity_input(block, net.velocity_input)
    was_training = net.training
    net.eval()
    try:
        device = next(net.parameters()).device
        t = {k: torch.as_tensor(np.asarray(v, dtype=np.float32), device=device)
             for k, v in block.items() if k != "traj_id"}
        pc0, hd0 = place.code(t["init_pos"]), hd.code(t["init_hd"])
        out = net(t["ego_vel"], pc0, hd0)
        dec_pos = place.decode(out.pc_logits, decode_k)
        dec_hd = hd.decode(softmax(out.hd_logits))
        cell = net.cell_states(t["ego_vel"], pc0, hd0) if lstm_cell else None
    finally:
        net.train(was_training)
    n = len(t["ego_vel"])
    traj_id = np.asarray(block["traj_id"], dtype=np.int64) if "traj_id" in block else np.full(n, -1, np.int64)
    arrays = {
        "activations": out.bottleneck,
        "lstm": out.lstm,
        "positions": t["target_pos"],
        "headings": t["target_hd"],
        "decoded_positions": dec_pos,
        "decoded_headings": dec_hd,
        "init_positions": t["init_pos"],
        "init_headings": t["init_hd"],
    }
    if cell is not None:
        arrays["lstm_cell"] = cell
    arrays = {k: v.float().cpu().numpy() for k, v in arrays.items()}
    arrays["traj_id"] = traj_id
    return arrays


def mixture_weights(n_cells: int, n_units: int, seed: int) -> np.ndarray:
    """Random readout weights (n_cells, n_units) float32, i.i.d. N(0, 1/n_cells), from ``seed``."""
    rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(7,)))
    return (rng.standard_normal((n_cells, n_units)) / np.sqrt(n_cells)).astype(np.float32)


@torch.no_grad()
def target_mixture(place: PlaceCells, positions: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Random linear mixtures of the place-cell targets: the *target null* of a run.

    Any linear read-out of the target code inherits its spatial scale, so with centre-surround (``dos``) targets
    random mixtures are band-limited maps whose 60° gridness is often high (a quarter of 256 mixtures of the 0.30 m
    DoS code beat 0.37). A trained unit counts as grid-like only when it beats these too (docs/results.md).

    Parameters
    ----------
    place : PlaceCells
    positions : numpy.ndarray of shape (..., 2), metres
    weights : numpy.ndarray of shape (P, U), from :func:`mixture_weights`

    Returns
    -------
    numpy.ndarray of shape (..., U) float32
    """
    code = place.code(torch.as_tensor(np.asarray(positions, dtype=np.float32), device=place.centres.device))
    return (code @ torch.as_tensor(weights, device=code.device)).cpu().numpy()


def export_shapes(net: GridCellNet, T: int, *, lstm_cell: bool = False) -> dict[str, tuple[int, ...]]:
    """Per-trajectory shape of every array key of an export (``lstm_cell`` adds the LSTM cell state's)."""
    shapes = {
        "activations": (T, net.bottleneck.out_features),
        "lstm": (T, net.hidden_size),
        "positions": (T, 2),
        "headings": (T,),
        "decoded_positions": (T, 2),
        "decoded_headings": (T,),
        "init_positions": (2,),
        "init_headings": (),
        "traj_id": (),
    }
    if lstm_cell:
        shapes["lstm_cell"] = (T, net.hidden_size)
    return shapes


def export_meta(place: PlaceCells, hd: HeadDirectionCells, extent, config: dict, seed, step: int, dt: float,
                split: str, geometry: Geometry | None = None) -> dict:
    """Constant keys of an export: arena, cell tunings, configuration and provenance.

    ``geometry`` is the dataset manifest's (docs/activations.md): the arena the positions were recorded in, which
    may differ from the training arena the place cells cover (:func:`check_data` checks that the positions lie in
    the latter); the key is left out when the dataset has none.
    """
    meta = {
        "extent": np.asarray(extent, dtype=np.float64).reshape(2, 2),
        "place_cell_centres": place.centres.cpu().numpy().astype(np.float64),
        "place_cell_sigma_m": np.float64(place.sigma_m),
        "hd_directions": hd.directions.cpu().numpy().astype(np.float64),
        "hd_kappa": np.float64(hd.kappa),
        "config": json.dumps(config, sort_keys=True, default=str),
        "seed": np.int64(-1 if seed is None else seed),
        "global_step": np.int64(step),
        "dt": np.float64(dt),
        "split": split,
    }
    if geometry is not None:
        meta["geometry"] = geometry.to_json()
    return meta


def iter_split(manifest: Manifest, split: str, fields=EXPORT_FIELDS, block_rows: int = 500,
               max_trajectories: int | None = None, velocity_field: str = "ego_vel",
               verify: bool = True) -> Iterator[dict]:
    """Blocks of at most ``block_rows`` trajectories of a split, in file order (bounded memory); each shard's
    sha256 is checked first unless ``verify`` is false (:func:`slgcm.data.shards.iter_shard_blocks`)."""
    read = tuple(velocity_field if f == "ego_vel" else f for f in fields)
    # traj_id is optional for foreign datasets; every other field is required and checked by the reader.
    read = tuple(f for f in read if f != "traj_id" or f in manifest.fields)
    left = max_trajectories
    for shard in manifest.split_shards(split):
        for block in iter_shard_blocks(manifest, shard, read, block_rows, verify=verify):
            if velocity_field != "ego_vel":
                block["ego_vel"] = block.pop(velocity_field)
            if left is not None:
                block = {k: v[:left] for k, v in block.items()}
                left -= len(block["ego_vel"])
            if len(block["ego_vel"]):
                yield block
            if left is not None and left <= 0:
                return


def untrained(loaded: Loaded) -> Loaded:
    """The checkpoint's network as it was before training: the same architecture and cell ensembles, its weights
    drawn afresh by the checkpoint's own initialisation scheme from the run's seed, ``global_step`` 0.

    One of the three nulls gridstats compares trained units against (docs/results.md). ``slgcm-train`` snapshots
    it at step 0 on whole trajectories; this one can be exported under any other setting (``--window-steps``).
    """
    net = copy.deepcopy(loaded.net)
    seed = 0 if loaded.seed is None else int(loaded.seed)
    state = torch.random.get_rng_state()
    try:
        torch.manual_seed(seed)
        net.reset_parameters(str(loaded.config["model"]["net"].get("init", "pytorch")))
    finally:
        torch.random.set_rng_state(state)  # the caller's stream is left as it was
    return dataclasses.replace(loaded, net=net, global_step=0)


def check_compatible(loaded: Loaded, manifest: Manifest) -> None:
    """Refuse a dataset whose step duration differs from the training data's.

    The network integrates per step: at another ``dt`` the same speeds mean other displacements, so the decoded
    positions would be silently wrong. Longer trajectories (another ``T``) and another arena are fine here; where
    the positions lie is :func:`check_data`'s. Checkpoints without the ``dataset`` provenance are not checked.

    Raises
    ------
    ConfigError
    """
    trained = loaded.config.get("dataset") or {}
    dt = trained.get("dt")
    if dt is not None and not np.isclose(float(dt), manifest.dt, rtol=1e-6, atol=0.0):
        raise ConfigError(f"expected a dataset with the training step dt = {dt} s, got dt = {manifest.dt} s in "
                          f"{manifest.root}; the network integrates per step, so its outputs would be wrong "
                          "(resample the log to the training dt, e.g. trajgen import --dt)")


#: How far (m) a position may lie outside the training free area before it counts as outside: float32 rounding and
#: foreign writers' margins (trajgen's robot keeps its clearance from every wall, so its positions lie well inside).
OUTSIDE_TOLERANCE_M = 0.01
#: Steps compared at most with the training speeds by :func:`check_data`: the first ones (32 MB each of float64 |v| and |ω|).
SPEED_SAMPLE_STEPS = 4_000_000


@dataclass(frozen=True)
class DataCheck:
    """What :func:`check_data` found in the trajectories a network is run on.

    Attributes
    ----------
    n_positions : int
        Ground-truth positions checked (``init_pos`` and every ``target_pos``).
    n_outside : int
        Those outside the training free area by more than ``OUTSIDE_TOLERANCE_M``.
    position_range : numpy.ndarray of shape (2, 2)
        ``[[xmin, xmax], [ymin, ymax]]`` of the positions (m).
    speed_warning : str or None
        :func:`slgcm.data.speeds.speed_warning` of the data's speeds against the checkpoint's record.
    """

    n_positions: int
    n_outside: int
    position_range: np.ndarray
    speed_warning: str | None

    @property
    def outside_fraction(self) -> float:
        """Fraction of the positions outside the training free area."""
        return self.n_outside / self.n_positions if self.n_positions else 0.0


def _span(extent) -> str:
    (x0, x1), (y0, y1) = np.asarray(extent, dtype=np.float64).reshape(2, 2)
    return f"x [{x0:.4g}, {x1:.4g}] y [{y0:.4g}, {y1:.4g}] m"


def training_area(loaded: Loaded) -> Geometry:
    """The free area the network's place cells were trained on: its geometry, or the rectangle of its extent."""
    place = loaded.place
    return place.geometry or Geometry.rectangle(place.extent.double().numpy())


def check_data(loaded: Loaded, manifest: Manifest, split: str = "eval", *, max_trajectories: int | None = None,
               velocity_field: str = "ego_vel", verify: bool = True, allow_outside: bool = False) -> DataCheck:
    """Check the trajectories a network is about to run on against what it was trained on, before anything runs.

    - ``dt`` must be the training ``dt`` (:func:`check_compatible`).
    - The dataset's arena may differ from the training arena (a log imported with ``trajgen import`` has its own),
      but every ground-truth position (``init_pos``, ``target_pos``) of the first ``max_trajectories`` trajectories
      of ``split`` must lie in the training free area (its geometry, else its extent), to within
      ``OUTSIDE_TOLERANCE_M``: the place cells cover that area only, so a position outside it cannot be decoded.
      With ``allow_outside`` such positions are allowed, with a :class:`slgcm.errors.DataWarning` giving the
      fraction outside.
    - Speeds far outside the training speeds recorded in the checkpoint (``config["dataset"]["speeds"]``;
      :func:`slgcm.data.speeds.speed_warning`) give a :class:`~slgcm.errors.DataWarning`; checkpoints without the
      record give none.

    One pass over the positions and velocities (no network), so an export or evaluation refused here writes nothing.

    Raises
    ------
    ConfigError
        For another ``dt``, or positions outside the training area without ``allow_outside``: naming both extents.
    """
    check_compatible(loaded, manifest)
    area = training_area(loaded)
    rectangle = loaded.place.geometry is None
    lo, hi = area.extent[:, 0] - OUTSIDE_TOLERANCE_M, area.extent[:, 1] + OUTSIDE_TOLERANCE_M
    n_pos = n_out = 0
    pmin, pmax = np.full(2, np.inf), np.full(2, -np.inf)
    lin: list[np.ndarray] = []
    ang: list[np.ndarray] = []
    kept = 0
    fields = ("init_pos", "target_pos", "ego_vel")
    for block in iter_split(manifest, split, fields=fields, block_rows=2000, max_trajectories=max_trajectories,
                            velocity_field=velocity_field, verify=verify):
        xy = np.concatenate([block["init_pos"].reshape(-1, 2), block["target_pos"].reshape(-1, 2)]).astype(np.float64)
        pmin, pmax = np.minimum(pmin, xy.min(0)), np.maximum(pmax, xy.max(0))
        n_pos += len(xy)
        if rectangle:
            n_out += int(((xy < lo) | (xy > hi)).any(axis=1).sum())
        else:
            n_out += int(area.outside(xy, OUTSIDE_TOLERANCE_M).sum())
        v, w = step_speeds(block["ego_vel"], manifest.dt)
        if kept < SPEED_SAMPLE_STEPS:
            lin.append(v)
            ang.append(w)
            kept += len(v)
    if n_pos == 0:
        raise ConfigError(f"expected trajectories in split {split!r} of {manifest.root}, got none")
    check = DataCheck(n_positions=n_pos, n_outside=n_out, position_range=np.stack([pmin, pmax], axis=1),
                      speed_warning=speed_warning((loaded.config.get("dataset") or {}).get("speeds"),
                                                  np.concatenate(lin), np.concatenate(ang)))
    where = (f"the network's training arena {_span(area.extent)} ({_describe(area)})")
    if n_out and not allow_outside:
        raise ConfigError(
            f"expected positions inside {where}, got {n_out:,} of {n_pos:,} positions ({100 * check.outside_fraction:.2f} %) "
            f"of split {split!r} outside it, the data spanning {_span(check.position_range)} in {manifest.root}; "
            "the place cells cover the training arena only, so positions outside it cannot be decoded: pass "
            "--allow-outside (allow_outside=True) to run anyway")
    if n_out:
        warnings.warn(f"{100 * check.outside_fraction:.2f} % of the positions ({n_out:,} of {n_pos:,}, spanning "
                      f"{_span(check.position_range)}) lie outside {where}; decoded positions there are meaningless",
                      DataWarning, stacklevel=2)
    if check.speed_warning:
        warnings.warn(check.speed_warning, DataWarning, stacklevel=2)
    return check


def _describe(g: Geometry) -> str:
    shape = g.shape or "polygon"
    holes = f", {len(g.holes)} hole{'s' * (len(g.holes) != 1)}" if g.holes else ""
    return f"{shape} of {len(g.boundary)} vertices{holes}"


def export_activations(ckpt: str | Path | Loaded, data: str | Path, out: str | Path, split: str = "eval",
                       batch_size: int = 500, max_trajectories: int | None = None,
                       target_null: str | Path | None = None, null_seed: int = 0, verify: bool = True,
                       lstm_cell: bool = False, window_steps: int | None = None,
                       untrained_network: bool = False, allow_outside: bool = False) -> Path:
    """Write the activations of a trained network over one split of a dataset.

    Parameters
    ----------
    ckpt : path or Loaded
        Checkpoint written by ``slgcm-train``.
    data : path
        Dataset directory.
    out : path
        Output file; its suffix picks the format (``.h5``, ``.npz``, ``.parquet``).
    split : str
    batch_size : int
        Trajectories per forward pass; memory is O(batch_size), not O(split).
    max_trajectories : int or None
        Export only the first n trajectories of the split.
    target_null : path or None
        Also write, in the same format, a null activations file for ``gridstats --null``: as many units as the
        linear layer, each a random linear mixture of the place-cell targets (:func:`target_mixture`) at the same
        positions, with ``null = "target_mixture"`` and ``null_seed`` among its constant keys.
    null_seed : int
        Seed of the mixture weights.
    verify : bool
        Check each shard's sha256 against the manifest before reading it.
    lstm_cell : bool
        Also write ``lstm_cell`` (n, T, hidden): the LSTM's cell state c_t after every step, beside its hidden
        state ``lstm``, so that gridstats can score it (``gridstats score --key lstm_cell``).
    window_steps : int or None
        K: cut every trajectory into its T // K consecutive windows of K steps, each started from the true pose
        before it (:func:`slgcm.data.inputs.tile_windows`), and write them as n·(T // K) trajectories of K steps,
        with the constant key ``window_steps``. How a network trained with ``data.window_steps=K`` is scored in
        the setting it learned; None (default): whole trajectories.
    untrained_network : bool
        Export the network before training instead (:func:`untrained`): the untrained-network null for an export
        setting the step-0 snapshot of ``slgcm-train`` does not cover (``--window-steps``).
    allow_outside : bool
        Run also where positions lie outside the network's training arena (a log from elsewhere), with a
        :class:`slgcm.errors.DataWarning` giving the fraction outside; without it they are a ``ConfigError``
        naming both extents (:func:`check_data`). The file's ``outside_fraction`` records the fraction.

    Returns
    -------
    pathlib.Path
        The file written (renamed from a temporary name only once complete).
    """
    loaded = ckpt if isinstance(ckpt, Loaded) else load_checkpoint(ckpt)
    if untrained_network:
        loaded = untrained(loaded)
    manifest = read_manifest(data)
    check_compatible(loaded, manifest)
    K = check_window_steps(window_steps, manifest.T, key="window_steps (--window-steps)")
    n = manifest.n_trajectories(split)
    if max_trajectories is not None:
        if max_trajectories < 1:
            raise ConfigError(f"expected max_trajectories >= 1, got {max_trajectories}")
        n = min(n, max_trajectories)
    n_source, T_out = n, manifest.T
    if K is not None:
        n, T_out = n * (manifest.T // K), K
    if batch_size < 1:
        raise ConfigError(f"expected batch_size >= 1, got {batch_size}")
    if target_null is not None:
        if Path(target_null).resolve() == Path(out).resolve():
            raise ConfigError(f"expected a target-null file other than the export itself, got {target_null}")
        if not 0 <= int(null_seed) < 2**63:
            raise ConfigError(f"expected a null seed (--null-seed) in [0, 2^63), got {null_seed}")
    velocity_field = loaded.config.get("data", {}).get("velocity_field", "ego_vel")
    checked = check_data(loaded, manifest, split, max_trajectories=n_source, velocity_field=velocity_field,
                         verify=verify, allow_outside=allow_outside)
    meta = export_meta(loaded.place, loaded.hd, manifest.extent, loaded.config, loaded.seed, loaded.global_step,
                       manifest.dt, split, manifest.geometry)
    meta["outside_fraction"] = np.float64(checked.outside_fraction)
    if isinstance(manifest.raw.get("source"), dict):
        meta["source"] = json.dumps(manifest.raw["source"], sort_keys=True, default=str)
    if K is not None:
        meta["window_steps"] = np.int64(K)
    shapes = export_shapes(loaded.net, T_out, lstm_cell=lstm_cell)
    with contextlib.ExitStack() as stack:
        writer = stack.enter_context(open_writer(out, n, shapes, meta))
        null_writer, weights = None, None
        if target_null is not None:
            null_shapes = {k: shapes[k] for k in ("activations", "positions", "headings", "traj_id")}
            null_meta = dict(meta, null="target_mixture", null_seed=np.int64(null_seed))
            null_writer = stack.enter_context(open_writer(target_null, n, null_shapes, null_meta))
            weights = mixture_weights(loaded.place.n_cells, shapes["activations"][-1], null_seed)
        for block in iter_split(manifest, split, block_rows=batch_size, max_trajectories=n_source,
                                velocity_field=velocity_field, verify=verify):
            if K is not None:
                block = tile_windows(block, K)
            arrays = run_network(loaded.net, loaded.place, loaded.hd, block, loaded.decode_k, lstm_cell=lstm_cell)
            writer.write(arrays)
            if null_writer is not None:
                assert weights is not None  # drawn with the null writer
                null_writer.write({"activations": target_mixture(loaded.place, arrays["positions"], weights),
                                   **{k: arrays[k] for k in ("positions", "headings", "traj_id")}})
        # the null first: an export under its final name always has its null beside it (experiment.sh skips the
        # export stage when both files are there)
        if null_writer is not None:
            null_writer.close()
        return writer.close()
