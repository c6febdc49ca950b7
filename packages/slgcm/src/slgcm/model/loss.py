"""Training loss: soft-target cross-entropy plus L2 weight decay on chosen weights."""

from __future__ import annotations

from collections.abc import Sequence
from typing import cast

import torch
from torch import nn
from torch.autograd.function import once_differentiable

from slgcm.errors import ConfigError
from slgcm.model.softmax import log_softmax

__all__ = ["soft_cross_entropy", "readout_cross_entropy", "l2_penalty", "recurrent_penalty", "activity_penalty",
           "DEFAULT_DECAYED"]

#: DeepMind's regulariser covers the linear layer and both readouts, weights only (models.md §1a).
DEFAULT_DECAYED = ("bottleneck.weight", "pc_head.weight", "hd_head.weight")


class _SoftCE(torch.autograd.Function):
    """Forward and backward in one pass each: the gradient is (softmax(z)·Σt − t) / rows, no graph of small ops."""

    @staticmethod
    def forward(ctx, z, t):
        rows = z.numel() // z.shape[-1]
        lse = torch.logsumexp(z, dim=-1, keepdim=True)
        tsum = t.sum(-1, keepdim=True)
        loss = ((lse * tsum).sum() - (t * z).sum()) / rows
        ctx.save_for_backward(z, lse, t, tsum)
        ctx.rows = rows
        return loss

    @staticmethod
    def backward(ctx, grad):
        z, lse, t, tsum = ctx.saved_tensors
        g = torch.sub(z, lse).exp_().mul_(tsum).sub_(t).mul_(grad / ctx.rows)
        return g, None


def soft_cross_entropy(logits: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """Cross-entropy ``−Σ_k t_k log softmax(z)_k`` of soft targets, averaged over every leading index.

    Parameters
    ----------
    logits : torch.Tensor of shape (..., K)
    targets : torch.Tensor of shape (..., K)
        Probability vectors (non-negative, summing to 1 over the last axis).

    Returns
    -------
    torch.Tensor
        Scalar, in nats.
    """
    # Equal to -(t * log_softmax(z)).sum(-1).mean(), without log_softmax in the graph.
    return _SoftCE.apply(logits.float(), targets.detach().to(torch.float32))


class _ReadoutCE(torch.autograd.Function):
    """Linear readouts and their soft-target cross-entropies as one autograd node.

    Arguments: ``z (R, D)``, then k targets ``(R, K_j)``, k weights ``(K_j, D)``, k biases ``(K_j,)``; returns k
    losses. The backward pass forms ``softmax(z W_j^T + b_j) − t_j`` once per head and scales the small weight
    matrices instead of the (R, K_j) gradient, which saves several passes over (R, K_j) arrays per step: at
    batch 256 the training step is about 1.3 times as fast as the separate readouts + :func:`soft_cross_entropy`
    (bench/slgcm_train_speed.py).
    """

    @staticmethod
    def forward(ctx, z, *args):
        k = len(args) // 3
        targets, weights, biases = args[:k], args[k : 2 * k], args[2 * k :]
        rows = z.shape[0]
        losses, logps = [], []
        for t, w, b in zip(targets, weights, biases, strict=True):
            # In z's dtype (bfloat16 under bf16 autocast, as nn.Linear would be), normalised in float32.
            # (.float() then log_softmax is twice as fast as log_softmax(..., dtype=float32) on a CPU)
            # (slgcm.model.softmax: torch's CPU kernel is slow for the 12 head-direction cells)
            lp = log_softmax(torch.addmm(b.to(z.dtype), z, w.to(z.dtype).T).float())
            # (t * lp).sum() rather than a dot product: torch.sum's pairwise summation keeps the loss to ~5e-9
            # relative at 6.5 million terms, against 4e-5 for BLAS's dot
            losses.append(-(t * lp).sum() / rows)
            logps.append(lp)
        ctx.save_for_backward(z, *targets, *weights, *logps)
        ctx.k = k
        ctx.set_materialize_grads(False)  # an unused loss passes None, and its head is skipped
        return tuple(losses)

    @staticmethod
    @once_differentiable
    def backward(ctx, *grads):
        k = ctx.k
        saved = ctx.saved_tensors
        z, targets, weights, logps = saved[0], saved[1 : k + 1], saved[k + 1 : 2 * k + 1], saved[2 * k + 1 :]
        rows = z.shape[0]
        dz: torch.Tensor | None = None
        dws: list[torch.Tensor | None] = [None] * k
        dbs: list[torch.Tensor | None] = [None] * k
        for j, (g, t, w, lp) in enumerate(zip(grads, targets, weights, logps, strict=True)):
            if g is None:
                continue
            s = g / rows
            # softmax − target (not in place: lp must survive a retain_graph backward or one loss at a time)
            d = lp.exp().sub_(t)
            if z.dtype == torch.float16:
                # float16 overflows at 65,504: scale before the products, as autocast's own backward would
                d.mul_(s)
                s = torch.ones((), dtype=d.dtype, device=d.device)
            dl = d.to(z.dtype)
            if ctx.needs_input_grad[0]:
                part = (w * s).to(z.dtype)
                dz = torch.mm(dl, part) if dz is None else dz.addmm_(dl, part)
            dws[j] = torch.mm(dl.T, z).to(w.dtype).mul_(s)
            dbs[j] = d.sum(0).mul_(s)
        return (dz, *([None] * k), *dws, *dbs)


def readout_cross_entropy(z: torch.Tensor, heads: Sequence[nn.Linear],
                          targets: Sequence[torch.Tensor]) -> tuple[torch.Tensor, ...]:
    """Soft-target cross-entropies of linear readouts, ``soft_cross_entropy(head(z), t)`` for each head.

    Equal to applying each head and :func:`soft_cross_entropy`, in value and gradient (the tests check both),
    but faster: the logits are never kept, only their float32 log-softmax.

    Parameters
    ----------
    z : torch.Tensor of shape (..., D)
        Readout input (the linear layer after dropout).
    heads : sequence of nn.Linear
        Readouts ``D → K_j``, each with a bias.
    targets : sequence of torch.Tensor of shape (..., K_j)
        Probability vectors (non-negative, summing to 1 over the last axis; the gradient relies on the sum),
        treated as constants.

    Returns
    -------
    tuple of torch.Tensor
        One scalar per head, in nats, averaged over every leading index.
    """
    if len(heads) != len(targets) or any(h.bias is None for h in heads):
        raise ConfigError(f"expected one target per head and heads with biases, got {len(heads)} heads and "
                          f"{len(targets)} targets")
    z2 = z.reshape(-1, z.shape[-1])
    ts = [t.detach().reshape(-1, t.shape[-1]).to(torch.float32) for t in targets]
    return _ReadoutCE.apply(z2, *ts, *(h.weight for h in heads), *(h.bias for h in heads))


def l2_penalty(net: nn.Module, weight_decay: float, names: Sequence[str] = DEFAULT_DECAYED) -> torch.Tensor:
    """``weight_decay · Σ ½ ||w||²`` over the named parameters (TF's ``l2_regularizer`` convention).

    Raises
    ------
    ConfigError
        When a name is not a parameter of ``net``.
    """
    params = dict(net.named_parameters())
    missing = [n for n in names if n not in params]
    if missing:
        raise ConfigError(f"expected weight-decay parameter names among {sorted(params)}, got unknown {missing}")
    if weight_decay == 0 or not names:
        return torch.zeros((), device=next(net.parameters()).device)
    # Python's sum (0 + t1 + t2 + ...) rather than a stacked reduction, whose order would change the last bits
    return cast(torch.Tensor, weight_decay * 0.5 * sum((params[n] ** 2).sum() for n in names))


def recurrent_penalty(lstm: torch.nn.LSTM, coefficient: float) -> torch.Tensor:
    """``coefficient · ½‖W_hh‖²`` over the LSTM's hidden-to-hidden weights (all four gates), a scalar.

    The recurrent-weight L2 of grid-pattern-formation's regime (``weight_decay`` 1e-4 on ``RNN.weight_hh``), which
    keeps the recurrent dynamics near the linear regime where centre-surround targets favour hexagons.
    Its gradient is ``coefficient · W_hh``.
    """
    w = cast(torch.Tensor, lstm.weight_hh_l0)  # nn.Module.__getattr__ types parameters as Tensor | Module
    return coefficient * 0.5 * (w * w).sum()


def activity_penalty(activations: torch.Tensor, coefficient: float) -> torch.Tensor:
    """``coefficient · mean(z²)`` over every element of ``activations`` (B, T, units), a scalar: an energy cost
    on the linear layer's activity (mean over batch, time and units, so it does not grow with the layer's width).

    Its gradient with respect to ``z`` is ``2 · coefficient · z / z.numel()``.
    """
    return coefficient * activations.float().pow(2).mean()

