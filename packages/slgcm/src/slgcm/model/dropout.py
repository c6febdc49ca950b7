"""Dropout whose Bernoulli mask comes from random *bits* rather than one random float per element.

On a CPU, ``torch.nn.functional.dropout`` spends most of its time in the Bernoulli sampler (about 12 % of a
training step of this network, bench/slgcm_train_speed.py). For p = 0.5 each random bit is one mask element,
so a mask costs n/8 random bytes (NumPy's PCG64) and one unpack. Other p whose keep probability is a multiple of
1/256 compare one random byte per element; any other p, and every non-CPU device, uses the stock dropout.

The generator is seeded from torch's global RNG at first use (and the DDP rank), so ``seed_everything`` makes the
masks reproducible.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
from torch import nn

__all__ = ["BitDropout"]


class _MaskMul(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x, mask, scale):
        # One conversion of the mask to x's dtype, shared by forward and backward: a product of two tensors of one
        # dtype is vectorised, a mixed uint8 one is not (converting first made forward + backward 0.77-0.94 times
        # as long, docs/benchmarks-history.md), for a saved multiplier 2 (bf16) or 4 (fp32) times the uint8 mask's size.
        # A uint8 mask already holds the scale (p = 0.5: values 0 and 2).
        m = mask.to(x.dtype)
        if mask.dtype != torch.uint8:
            m.mul_(scale)
        ctx.save_for_backward(m)
        return x * m

    @staticmethod
    def backward(ctx, grad):
        (m,) = ctx.saved_tensors
        return grad * m, None, None


class BitDropout(nn.Dropout):
    """Drop-in ``nn.Dropout`` (same ``p``, same expectation 1/(1 − p) scaling) with a faster CPU mask."""

    def __init__(self, p: float = 0.5):
        super().__init__(p)
        self._rng: np.random.Generator | None = None
        keep = 256 * (1 - p)
        self._threshold = int(round(keep)) if abs(keep - round(keep)) < 1e-9 else None

    def _generator(self) -> np.random.Generator:
        if self._rng is None:
            rank = torch.distributed.get_rank() if torch.distributed.is_initialized() else 0
            self._rng = np.random.default_rng([int(torch.randint(0, 2**62, (1,)).item()), rank])
        return self._rng

    def rng_state(self) -> Mapping[str, Any] | None:
        """State of the mask generator (``None`` before first use), stored in checkpoints for exact resumes."""
        return None if self._rng is None else self._rng.bit_generator.state

    def set_rng_state(self, state: Mapping[str, Any] | None) -> None:
        """Restore a state from :meth:`rng_state` (``None``: seed afresh from torch's RNG at next use)."""
        if state is None:
            self._rng = None
            return
        rng = np.random.default_rng()
        rng.bit_generator.state = state
        self._rng = rng

    def _mask(self, shape: torch.Size) -> torch.Tensor:
        """The keep mask of this shape: uint8 multipliers 0 / 2 for p = 0.5, else booleans."""
        n = int(np.prod(shape))
        rng = self._generator()
        if self.p == 0.5 and n % 8 == 0:
            bits = np.unpackbits(np.frombuffer(rng.bytes(n // 8), dtype=np.uint8))
            np.left_shift(bits, 1, out=bits)  # 0 or 2 = 1 / (1 - p): the multiplier itself, in uint8
            return torch.from_numpy(bits).view(shape)
        raw = torch.from_numpy(np.frombuffer(rng.bytes(n), dtype=np.uint8).copy())
        assert self._threshold is not None  # forward() takes torch's dropout when p is not a multiple of 1/256
        return (raw < self._threshold).view(shape)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.training or self.p == 0:
            return x
        if x.device.type != "cpu" or self._threshold is None or x.dtype not in (torch.float32, torch.bfloat16):
            return nn.functional.dropout(x, self.p, True)
        return _MaskMul.apply(x, self._mask(x.shape), 1.0 / (1.0 - self.p))
