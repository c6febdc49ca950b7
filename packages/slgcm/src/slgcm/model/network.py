"""The grid-cell network of Banino et al. 2018 as a plain ``nn.Module``.

``ego_vel (B, T, 3) → LSTM(128) → linear layer (256, no bias) → dropout 0.5 → place-cell logits (N) and
head-direction logits (M)``, with the LSTM's initial state a linear map of the place- and head-direction codes at
t = 0 (Eqs. 3 and 4 of the paper).
"""

from __future__ import annotations

import math
from typing import NamedTuple, cast

import torch
from torch import nn

from slgcm.errors import ConfigError
from slgcm.model.dropout import BitDropout

__all__ = ["GridCellNet", "NetOutput", "Features", "INIT_SCHEMES"]

INIT_SCHEMES = ("pytorch", "sonnet")


class NetOutput(NamedTuple):
    """Per-step outputs of :class:`GridCellNet` (B trajectories of T steps)."""

    pc_logits: torch.Tensor  #: (B, T, N) place-cell logits
    hd_logits: torch.Tensor  #: (B, T, M) head-direction logits
    bottleneck: torch.Tensor  #: (B, T, bottleneck_size) linear-layer activations, before dropout
    lstm: torch.Tensor  #: (B, T, hidden_size) LSTM hidden state


class Features(NamedTuple):
    """What :meth:`GridCellNet.features` computes before the readouts (B trajectories of T steps)."""

    lstm: torch.Tensor  #: (B, T, hidden_size) LSTM hidden state
    bottleneck: torch.Tensor  #: (B, T, bottleneck_size) linear-layer activations (after the ReLU if any), before dropout
    readout_input: torch.Tensor  #: (B, T, bottleneck_size) the same after dropout (equal to it in eval mode)


def _trunc_normal_(t: torch.Tensor, std: float) -> None:
    nn.init.trunc_normal_(t, mean=0.0, std=std, a=-2 * std, b=2 * std)


class GridCellNet(nn.Module):
    """LSTM path integrator with place- and head-direction-cell readouts.

    Parameters
    ----------
    n_place : int
        Number of place cells N (readout size and initial-state input).
    n_hd : int
        Number of head-direction cells M.
    input_size : int
        Size of the velocity input (3: ``[v, sin ω·dt, cos ω·dt]``).
    hidden_size : int
        LSTM units (128 in the paper and in DeepMind's code).
    bottleneck_size : int
        Units of the linear layer whose activations are scored for gridness (256).
    dropout : float
        Dropout probability on the linear layer (0.5; DeepMind's TF1 code passes 0.5 as keep_prob, the same).
    bottleneck_bias : bool
        Bias on the linear layer (DeepMind: none, ``model_bottleneck_has_bias=False``).
    forget_bias : float
        Constant added to the forget-gate bias. Sonnet 1's ``LSTM`` adds +1 in every step; PyTorch's has none.
        Because the LSTM biases carry no weight decay, initialising the bias to +1 trains identically.
    bottleneck_activation : {"none", "relu"}
        ``none``: the linear layer of Banino et al. and DeepMind. ``relu``: non-negative activations, the
        constraint under which Sorscher et al. (2023) derive hexagonal grids from centre-surround targets.
    lstm_activation : {"none", "relu"}
        ``relu``: the linear layer reads ``relu(h_t)`` instead of the LSTM output ``h_t`` (which lies in (−1, 1)),
        so that, with ``bottleneck_activation="relu"`` too, the whole path to the scored units is non-negative.
    init : {"pytorch", "sonnet"}
        ``pytorch``: PyTorch's defaults (uniform). ``sonnet``: truncated normal with σ = 1/√(in + hidden) for the
        LSTM (Sonnet ``gated_rnn.py``) and σ = 1/√fan_in for every linear layer, zero biases (Sonnet ``Linear``).
    """

    #: the velocity input it was built for (``data.velocity_input``; set by :func:`slgcm.training.build.build_parts`)
    velocity_input: str = "egocentric"

    def __init__(self, n_place: int, n_hd: int, input_size: int = 3, hidden_size: int = 128,
                 bottleneck_size: int = 256, dropout: float = 0.5, bottleneck_bias: bool = False,
                 forget_bias: float = 1.0, init: str = "pytorch", bottleneck_activation: str = "none",
                 lstm_activation: str = "none"):
        super().__init__()
        if init not in INIT_SCHEMES:
            raise ConfigError(f"expected model.net.init in {INIT_SCHEMES}, got {init!r}")
        if bottleneck_activation not in ("none", "relu"):
            raise ConfigError(f"expected model.net.bottleneck_activation in ('none', 'relu'), got "
                              f"{bottleneck_activation!r}")
        if lstm_activation not in ("none", "relu"):
            raise ConfigError(f"expected model.net.lstm_activation in ('none', 'relu'), got {lstm_activation!r}")
        self.bottleneck_activation, self.lstm_activation = bottleneck_activation, lstm_activation
        if not 0.0 <= dropout < 1.0:
            raise ConfigError(f"expected 0 <= dropout < 1, got {dropout}")
        self.hidden_size, self.forget_bias = hidden_size, forget_bias
        # Eqs. 3-4: separate maps of the place and head-direction codes, for the cell and the hidden state.
        self.init_c_pc = nn.Linear(n_place, hidden_size)
        self.init_c_hd = nn.Linear(n_hd, hidden_size, bias=False)
        self.init_h_pc = nn.Linear(n_place, hidden_size)
        self.init_h_hd = nn.Linear(n_hd, hidden_size, bias=False)
        self.lstm = nn.LSTM(input_size, hidden_size, batch_first=True)
        self.bottleneck = nn.Linear(hidden_size, bottleneck_size, bias=bottleneck_bias)
        self.dropout = BitDropout(dropout)
        self.pc_head = nn.Linear(bottleneck_size, n_place)
        self.hd_head = nn.Linear(bottleneck_size, n_hd)
        self.reset_parameters(init)

    @torch.no_grad()
    def reset_parameters(self, init: str = "pytorch") -> None:
        """(Re)initialise every weight with the named scheme, then add the forget-gate bias."""
        for m in self.modules():
            if isinstance(m, (nn.Linear, nn.LSTM)):
                m.reset_parameters()
        if init == "sonnet":
            std = 1.0 / math.sqrt(self.lstm.input_size + self.hidden_size)
            for name, p in self.lstm.named_parameters():
                _trunc_normal_(p, std) if name.startswith("weight") else p.zero_()
            for m in self.modules():
                if isinstance(m, nn.Linear):
                    _trunc_normal_(m.weight, 1.0 / math.sqrt(m.in_features))
                    if m.bias is not None:
                        m.bias.zero_()
        h = self.hidden_size
        # PyTorch gate order is (input, forget, cell, output).
        cast(torch.Tensor, self.lstm.bias_ih_l0)[h : 2 * h] += self.forget_bias

    def initial_state(self, pc0: torch.Tensor, hd0: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """LSTM state at t = 0 from the codes of the starting pose.

        Parameters
        ----------
        pc0 : torch.Tensor of shape (B, N)
            Place-cell code of the initial position.
        hd0 : torch.Tensor of shape (B, M)
            Head-direction code of the initial heading.

        Returns
        -------
        h0, c0 : torch.Tensor of shape (B, hidden_size)
        """
        h0 = self.init_h_pc(pc0) + self.init_h_hd(hd0)
        c0 = self.init_c_pc(pc0) + self.init_c_hd(hd0)
        return h0, c0

    def features(self, ego_vel: torch.Tensor, pc0: torch.Tensor, hd0: torch.Tensor) -> Features:
        """LSTM states and linear-layer activations, without the readouts (the training loss applies them itself,
        :func:`slgcm.model.loss.readout_cross_entropy`).

        Parameters
        ----------
        ego_vel : torch.Tensor of shape (B, T, input_size)
            ``[v (m/s), sin ω·dt, cos ω·dt]`` per step.
        pc0 : torch.Tensor of shape (B, N)
        hd0 : torch.Tensor of shape (B, M)
        """
        h0, c0 = self.initial_state(pc0, hd0)
        lstm, _ = self.lstm(ego_vel, (h0.unsqueeze(0), c0.unsqueeze(0)))
        # lstm_activation="relu": the linear layer reads a non-negative LSTM output (``lstm`` stays the raw h_t)
        bottleneck = self.bottleneck(torch.relu(lstm) if self.lstm_activation == "relu" else lstm)
        if self.bottleneck_activation == "relu":
            bottleneck = torch.relu(bottleneck)
        return Features(lstm, bottleneck, self.dropout(bottleneck))

    @torch.no_grad()
    def cell_states(self, ego_vel: torch.Tensor, pc0: torch.Tensor, hd0: torch.Tensor) -> torch.Tensor:
        """The LSTM's cell state c_t after every step, (B, T, hidden_size) (arguments as :meth:`features`).

        ``torch.nn.LSTM`` returns only the last cell state, so this unrolls the same weights one step at a time
        (gates in PyTorch's order: input, forget, cell, output). For export, not training: about T times slower
        than the fused LSTM, without gradients.
        """
        h, c = self.initial_state(pc0, hd0)
        # nn.Module.__getattr__ types the LSTM's parameters as Tensor | Module
        w_ih, w_hh, b_ih, b_hh = (cast(torch.Tensor, getattr(self.lstm, name)) for name in
                                  ("weight_ih_l0", "weight_hh_l0", "bias_ih_l0", "bias_hh_l0"))
        bias = b_ih + b_hh
        x_proj = ego_vel @ w_ih.T + bias  # (B, T, 4H): the input's share of every gate, for all steps at once
        out = []
        for t in range(ego_vel.shape[1]):
            i, f, g, o = (x_proj[:, t] + h @ w_hh.T).chunk(4, dim=-1)
            c = torch.sigmoid(f) * c + torch.sigmoid(i) * torch.tanh(g)
            h = torch.sigmoid(o) * torch.tanh(c)
            out.append(c)
        return torch.stack(out, dim=1)

    def readout(self, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Place-cell (..., N) and head-direction (..., M) logits of readout inputs z (..., bottleneck_size)."""
        return self.pc_head(z), self.hd_head(z)

    def outputs(self, f: Features) -> NetOutput:
        """:class:`NetOutput` of computed :class:`Features` (the readouts applied to their readout input)."""
        return NetOutput(*self.readout(f.readout_input), f.bottleneck, f.lstm)

    def forward(self, ego_vel: torch.Tensor, pc0: torch.Tensor, hd0: torch.Tensor) -> NetOutput:
        """Run the network over whole trajectories (arguments as :meth:`features`): features, then readouts."""
        return self.outputs(self.features(ego_vel, pc0, hd0))
