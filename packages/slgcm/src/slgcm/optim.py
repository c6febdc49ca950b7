"""A TensorFlow-1-faithful RMSProp, the optimiser of DeepMind's grid-cell code.

``tf.train.RMSPropOptimizer`` (TF 1.x ``training_ops.ApplyRMSProp``) differs from ``torch.optim.RMSprop`` in
four ways that matter under DeepMind's settings (models.md §5): decay 0.9, ε inside the square root, the mean
square initialised to **1** (not 0), and momentum applied to the scaled step:

.. math::

    ms \\leftarrow \\rho\\, ms + (1-\\rho)\\, g^2 \\qquad
    mom \\leftarrow \\mu\\, mom + \\eta\\, g / \\sqrt{ms + \\epsilon} \\qquad
    w \\leftarrow w - mom

Element-wise gradient-value clipping (DeepMind's ``clip_all_gradients``) is done by Lightning:
``trainer.gradient_clip_val=1e-5 trainer.gradient_clip_algorithm=value``.
"""

from __future__ import annotations

import torch
from torch.optim import Optimizer

from slgcm.errors import ConfigError

__all__ = ["TFRMSProp"]


class TFRMSProp(Optimizer):
    """RMSProp with TF1 semantics.

    Parameters
    ----------
    params : iterable
        Parameters or parameter groups.
    lr : float
        Learning rate η (DeepMind: 1e-5).
    decay : float
        ρ, the discount of the mean square (TF default 0.9).
    momentum : float
        μ (DeepMind: 0.9).
    eps : float
        ε inside the square root (TF default 1e-10).
    initial_ms : float
        Initial value of the mean-square slot (TF1: 1.0).
    """

    def __init__(self, params, lr: float = 1e-5, decay: float = 0.9, momentum: float = 0.9, eps: float = 1e-10,
                 initial_ms: float = 1.0):
        if lr <= 0 or not 0 <= decay < 1 or momentum < 0 or eps < 0:
            raise ConfigError(
                f"expected lr > 0, 0 <= decay < 1, momentum >= 0, eps >= 0, got {lr}, {decay}, {momentum}, {eps}"
            )
        super().__init__(params, dict(lr=lr, decay=decay, momentum=momentum, eps=eps, initial_ms=initial_ms))

    @torch.no_grad()
    def step(self, closure=None):
        loss = None
        if closure is not None:
            with torch.enable_grad():
                loss = closure()
        for group in self.param_groups:
            lr, rho, mu, eps = group["lr"], group["decay"], group["momentum"], group["eps"]
            for p in group["params"]:
                if p.grad is None:
                    continue
                g = p.grad
                state = self.state[p]
                if not state:
                    state["ms"] = torch.full_like(p, group["initial_ms"], memory_format=torch.preserve_format)
                    state["mom"] = torch.zeros_like(p, memory_format=torch.preserve_format)
                ms, mom = state["ms"], state["mom"]
                ms.mul_(rho).addcmul_(g, g, value=1 - rho)
                mom.mul_(mu).addcdiv_(g, (ms + eps).sqrt_(), value=lr)
                p.sub_(mom)
        return loss
