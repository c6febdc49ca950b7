"""The network online: a TorchScript step function written by ``slgcm-export --step-function`` (docs/step-function.md).

The file holds the trained weights, the place-cell centres and head-direction preferred directions, and a JSON
header (``extra_files["meta.json"]``), so that a runner that does not import slgcm (``packages/gridnav``) can build
the initial state from a pose, step the network on one velocity at a time and decode its position and heading,
with nothing but ``torch.jit.load``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, cast

import torch
from torch import nn

from slgcm.atomic import atomic_path
from slgcm.data.inputs import input_size
from slgcm.errors import ConfigError
from slgcm.training.build import Loaded, load_checkpoint

__all__ = ["STEP_FORMAT", "STEP_FORMAT_VERSION", "StepFunction", "step_function_meta", "write_step_function"]

#: ``format`` of the header, and its version: a reader refuses any other.
STEP_FORMAT = "slgcm-step-function"
STEP_FORMAT_VERSION = 1

_TARGETS = {"softmax": 0, "dos": 1, "onehot": 2}


class StepFunction(nn.Module):
    """A trained :class:`slgcm.model.network.GridCellNet` unrolled one step at a time, dropout off.

    Every method takes a batch of B robots (B may be 1). Units: metres, radians, the network input of one step as
    in :mod:`slgcm.data.inputs`.
    """

    if TYPE_CHECKING:  # the buffers registered in __init__, for the type checker (TorchScript reads no strings)
        w_ih: torch.Tensor
        w_hh: torch.Tensor
        b_ih: torch.Tensor
        b_hh: torch.Tensor
        init_c_pc_w: torch.Tensor
        init_c_pc_b: torch.Tensor
        init_h_pc_w: torch.Tensor
        init_h_pc_b: torch.Tensor
        init_c_hd_w: torch.Tensor
        init_h_hd_w: torch.Tensor
        bottleneck_w: torch.Tensor
        bottleneck_b: torch.Tensor
        pc_w: torch.Tensor
        pc_b: torch.Tensor
        hd_w: torch.Tensor
        hd_b: torch.Tensor
        centres: torch.Tensor
        extent: torch.Tensor
        directions: torch.Tensor

    def __init__(self, loaded: Loaded):
        super().__init__()
        net, place, hd = loaded.net, loaded.place, loaded.hd

        def buf(t: torch.Tensor) -> torch.Tensor:
            return t.detach().to(torch.float32).clone()

        w = {name: cast(torch.Tensor, getattr(net.lstm, name)) for name in
             ("weight_ih_l0", "weight_hh_l0", "bias_ih_l0", "bias_hh_l0")}
        self.register_buffer("w_ih", buf(w["weight_ih_l0"]))
        self.register_buffer("w_hh", buf(w["weight_hh_l0"]))
        self.register_buffer("b_ih", buf(w["bias_ih_l0"]))
        self.register_buffer("b_hh", buf(w["bias_hh_l0"]))
        self.register_buffer("init_c_pc_w", buf(net.init_c_pc.weight))
        self.register_buffer("init_c_pc_b", buf(cast(torch.Tensor, net.init_c_pc.bias)))
        self.register_buffer("init_h_pc_w", buf(net.init_h_pc.weight))
        self.register_buffer("init_h_pc_b", buf(cast(torch.Tensor, net.init_h_pc.bias)))
        self.register_buffer("init_c_hd_w", buf(net.init_c_hd.weight))
        self.register_buffer("init_h_hd_w", buf(net.init_h_hd.weight))
        self.register_buffer("bottleneck_w", buf(net.bottleneck.weight))
        b = net.bottleneck.bias
        self.register_buffer("bottleneck_b", buf(b) if b is not None else torch.zeros(net.bottleneck.out_features))
        self.register_buffer("pc_w", buf(net.pc_head.weight))
        self.register_buffer("pc_b", buf(cast(torch.Tensor, net.pc_head.bias)))
        self.register_buffer("hd_w", buf(net.hd_head.weight))
        self.register_buffer("hd_b", buf(cast(torch.Tensor, net.hd_head.bias)))
        self.register_buffer("centres", buf(place.centres))
        self.register_buffer("extent", buf(place.extent))
        self.register_buffer("directions", buf(hd.directions))
        self.sigma_m: float = float(place.sigma_m)
        self.surround_scale: float = float(place.surround_scale)
        self.targets: int = _TARGETS[place.targets]
        self.kappa: float = float(hd.kappa)
        self.decode_k: int = int(loaded.decode_k)
        self.hidden_size: int = int(net.hidden_size)
        self.input_size: int = int(net.lstm.input_size)
        self.lstm_relu: bool = net.lstm_activation == "relu"
        self.bottleneck_relu: bool = net.bottleneck_activation == "relu"

    def _log_gauss(self, pos: torch.Tensor) -> torch.Tensor:
        # slgcm.model.cells.PlaceCells._log_gauss, its CPU path (the same rounding as the offline network on a CPU)
        mid = self.extent.mean(-1)
        c = self.centres - mid
        x = pos.reshape(-1, 2) - mid
        inv = 1.0 / (self.sigma_m * self.sigma_m)
        rhs = torch.cat([c.t() * inv, (c * c).sum(-1, keepdim=True).t() * (-0.5 * inv)])
        a = torch.mm(torch.cat([x, torch.ones_like(x[:, :1])], 1), rhs)
        return a - a.amax(-1, keepdim=True)

    @torch.jit.export
    def place_code(self, pos: torch.Tensor) -> torch.Tensor:
        """Place-cell code (B, N) of positions (B, 2) in metres (the training targets)."""
        a = self._log_gauss(pos.to(torch.float32))
        if self.targets == 2:
            return nn.functional.one_hot(a.argmax(-1), self.centres.shape[0]).to(torch.float32)
        if self.targets == 1:
            raw = torch.softmax(a.clamp_min(-60.0), -1) - torch.softmax((a / self.surround_scale).clamp_min(-60.0), -1)
            raw = raw - raw.min(-1, keepdim=True).values
            mass = raw.sum(-1, keepdim=True)
            return torch.where(mass > 0, raw / mass, torch.softmax(a.clamp_min(-60.0), -1))
        return torch.softmax(a.clamp_min(-60.0), -1)

    @torch.jit.export
    def hd_code(self, hd: torch.Tensor) -> torch.Tensor:
        """Head-direction code (B, M) of headings (B,) in radians."""
        return torch.softmax(self.kappa * torch.cos(hd.to(torch.float32).unsqueeze(-1) - self.directions), -1)

    @torch.jit.export
    def initial_state(self, pos: torch.Tensor, hd: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """LSTM state ``(h, c)``, each (B, hidden), from positions (B, 2) m and headings (B,) rad (Eqs. 3-4)."""
        pc0, hd0 = self.place_code(pos), self.hd_code(hd)
        h = pc0 @ self.init_h_pc_w.t() + self.init_h_pc_b + hd0 @ self.init_h_hd_w.t()
        c = pc0 @ self.init_c_pc_w.t() + self.init_c_pc_b + hd0 @ self.init_c_hd_w.t()
        return h, c

    @torch.jit.export
    def decode(self, g: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Decoded position (B, 2) m (mean of the top-k place-cell centres) and heading (B,) rad of g (B, U)."""
        pc_logits = g @ self.pc_w.t() + self.pc_b
        hd_probs = torch.softmax(g @ self.hd_w.t() + self.hd_b, -1)
        idx = pc_logits.topk(self.decode_k, dim=-1).indices
        pos = self.centres[idx].mean(-2)
        s = (hd_probs * torch.sin(self.directions)).sum(-1)
        c = (hd_probs * torch.cos(self.directions)).sum(-1)
        return pos, torch.atan2(s, c)

    def forward(self, h: torch.Tensor, c: torch.Tensor, x: torch.Tensor) -> tuple[
            torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """One step on the network inputs x (B, input_size): ``(h, c, g, position (B, 2) m, heading (B,) rad)``.

        g (B, U) is the linear layer's activity (after its ReLU if any), the units gridstats scores.
        """
        gates = x.to(torch.float32) @ self.w_ih.t() + self.b_ih + h @ self.w_hh.t() + self.b_hh
        i, f, gg, o = gates.chunk(4, dim=-1)
        c = torch.sigmoid(f) * c + torch.sigmoid(i) * torch.tanh(gg)
        h = torch.sigmoid(o) * torch.tanh(c)
        z = torch.relu(h) if self.lstm_relu else h
        g = z @ self.bottleneck_w.t() + self.bottleneck_b
        if self.bottleneck_relu:
            g = torch.relu(g)
        pos, heading = self.decode(g)
        return h, c, g, pos, heading

    @torch.jit.export
    def step(self, h: torch.Tensor, c: torch.Tensor, x: torch.Tensor) -> tuple[
            torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """The same as :meth:`forward`."""
        return self.forward(h, c, x)


def step_function_meta(loaded: Loaded) -> dict:
    """The header of a step-function file (docs/step-function.md)."""
    from slgcm.outputs.export import training_area

    velocity_input = str(loaded.net.velocity_input)
    dt = (loaded.config.get("dataset") or {}).get("dt")
    if dt is None:
        raise ConfigError("expected a checkpoint with the training step dt (its config's dataset.dt), got none; "
                          "retrain with this slgcm, which records it")
    if input_size(velocity_input) != loaded.net.lstm.input_size:
        raise ConfigError(f"expected a network input of {input_size(velocity_input)} for velocity input "
                          f"{velocity_input!r}, got {loaded.net.lstm.input_size}")
    return {
        "format": STEP_FORMAT,
        "version": STEP_FORMAT_VERSION,
        "dt": float(dt),
        "velocity_input": velocity_input,
        "input_size": int(loaded.net.lstm.input_size),
        "hidden_size": int(loaded.net.hidden_size),
        "bottleneck_size": int(loaded.net.bottleneck.out_features),
        "n_place": int(loaded.place.n_cells),
        "n_hd": int(loaded.hd.n_cells),
        "decode_k": int(loaded.decode_k),
        "place_cell_centres": loaded.place.centres.double().tolist(),
        "place_cell_sigma_m": float(loaded.place.sigma_m),
        "place_cell_targets": loaded.place.targets,
        "hd_directions": loaded.hd.directions.double().tolist(),
        "hd_kappa": float(loaded.hd.kappa),
        "extent": loaded.place.extent.double().tolist(),
        "geometry": json.loads(training_area(loaded).to_json()),
        "seed": -1 if loaded.seed is None else int(loaded.seed),
        "global_step": int(loaded.global_step),
    }


def write_step_function(ckpt: str | Path | Loaded, out: str | Path, *, untrained_network: bool = False) -> Path:
    """Write the TorchScript step function of a checkpoint to ``out`` (a temporary name, then renamed).

    Parameters
    ----------
    ckpt : path or Loaded
        Checkpoint written by ``slgcm-train``.
    out : path
        The file (``.pt``), read with ``torch.jit.load(out, _extra_files={"meta.json": ""})``.
    untrained_network : bool
        The network before training instead (:func:`slgcm.outputs.export.untrained`): the untrained null.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    ConfigError
        For a missing output folder, or a checkpoint without its training dt.
    OSError
        When the file cannot be written (slgcm-export: exit 1).
    """
    from slgcm.outputs.export import untrained

    loaded = ckpt if isinstance(ckpt, Loaded) else load_checkpoint(ckpt)
    if untrained_network:
        loaded = untrained(loaded)
    meta = step_function_meta(loaded)
    module = torch.jit.script(StepFunction(loaded).eval())
    out = Path(out)
    if not out.parent.is_dir():
        got = "a file" if out.parent.exists() else "none"
        raise ConfigError(f"expected an existing directory for {out}, got {got} at {out.parent}; create the "
                          "directory first or choose another --step-function path")
    with atomic_path(out) as tmp:
        try:
            torch.jit.save(module, str(tmp), _extra_files={"meta.json": json.dumps(meta, sort_keys=True)})
        except RuntimeError as exc:  # torch reports a failed write (permissions, a full disk) as RuntimeError
            raise OSError(f"could not write {out}: {str(exc).strip().splitlines()[0] if str(exc) else exc}") from None
    return out
