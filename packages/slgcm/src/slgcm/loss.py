"""Training loss: soft-target cross-entropy plus L2 weight decay on chosen weights."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from slgcm.errors import ConfigError

__all__ = ["soft_cross_entropy", "l2_penalty", "DEFAULT_DECAYED"]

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
    return weight_decay * 0.5 * sum((params[n] ** 2).sum() for n in names)
