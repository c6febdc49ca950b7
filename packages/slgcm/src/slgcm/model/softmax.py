"""Softmax and log-softmax along the last axis, fast when that axis is short (the 12 head-direction cells).

On a CPU, ``torch.softmax`` and ``torch.log_softmax`` vectorise along the softmax axis, so an axis shorter than
the vector width runs one row at a time: for (25,600, 12) float32 arrays they took 5.7 ms each on one thread (3.3
on two), against about 1 ms for the same values from reductions that vectorise across rows (the row maximum,
``exp``, the row sum; docs/benchmarks-history.md). The algorithm is torch's own (shift by the row maximum, then normalise),
so the results agree to rounding (within 4e-7 for probabilities, 2e-6 for log-probabilities, in float32), though
not bit for bit. Other axes, devices and dtypes, and inputs that need a gradient, go to torch.
"""

from __future__ import annotations

import torch

__all__ = ["softmax", "log_softmax", "SHORT_AXIS"]

#: Last-axis lengths below this take the row-reduction path on a CPU (torch's kernel is as fast from 16 on).
SHORT_AXIS = 16


def _short(x: torch.Tensor) -> bool:
    # (the in-place steps below are not differentiable: a tensor that needs a gradient goes to torch)
    return (x.device.type == "cpu" and x.dtype in (torch.float32, torch.float64) and x.dim() > 0
            and 0 < x.shape[-1] < SHORT_AXIS
            and not (x.requires_grad and torch.is_grad_enabled()))


def softmax(x: torch.Tensor) -> torch.Tensor:
    """``torch.softmax(x, -1)``, faster for a last axis shorter than :data:`SHORT_AXIS` on a CPU.

    Parameters
    ----------
    x : torch.Tensor of shape (..., K)

    Returns
    -------
    torch.Tensor of shape (..., K)
        Non-negative, summing to 1 along the last axis.
    """
    if not _short(x):
        return torch.softmax(x, -1)
    e = torch.sub(x, x.amax(-1, keepdim=True)).exp_()
    return e.div_(e.sum(-1, keepdim=True))


def log_softmax(x: torch.Tensor) -> torch.Tensor:
    """``torch.log_softmax(x, -1)``: the log-probabilities (..., K) of :func:`softmax`, by the same fast path."""
    if not _short(x):
        return torch.log_softmax(x, -1)
    s = torch.sub(x, x.amax(-1, keepdim=True))
    return s.sub_(s.exp().sum(-1, keepdim=True).log_())
