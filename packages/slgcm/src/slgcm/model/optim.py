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
            params, grads, mss, moms = [], [], [], []
            for p in group["params"]:
                if p.grad is None:
                    continue
                state = self.state[p]
                if not state:
                    state["ms"] = torch.full_like(p, group["initial_ms"], memory_format=torch.preserve_format)
                    state["mom"] = torch.zeros_like(p, memory_format=torch.preserve_format)
                params.append(p)
                grads.append(p.grad)
                mss.append(state["ms"])
                moms.append(state["mom"])
            if not params:
                continue
            # One multi-tensor kernel per operation instead of a Python loop over parameters.
            torch._foreach_mul_(mss, rho)
            torch._foreach_addcmul_(mss, grads, grads, value=1 - rho)
            denom = torch._foreach_add(mss, eps)
            torch._foreach_sqrt_(denom)
            torch._foreach_mul_(moms, mu)
            torch._foreach_addcdiv_(moms, grads, denom, value=lr)
            torch._foreach_sub_(params, moms)
        return loss
