#!/usr/bin/env python
"""How much of the place-cell cross-entropy a network can learn, for a choice of targets.

    python scripts/target_information.py --targets dos --n-cells 512 --sigma 0.35 [--side 6.4] [--samples 20000]

A network that ignores its input can still predict the marginal target distribution (the mean of the targets over
the arena); what position information can add on top is the mutual information between position and cell,
I = H(mean target) − mean H(target), in nats. Gaussian targets narrower than the centre spacing leave several nats
to learn; difference-of-softmaxes targets leave about a tenth of a nat, which is why the DoS place loss barely
moves from ln N while the head-direction loss dominates (docs/results.md). Positions are uniform over a square of
side ``--side`` metres, drawn from ``--seed``; the cell centres come from ``--seed`` as in training.
"""

from __future__ import annotations

import argparse

import torch

from slgcm.model.cells import PlaceCells


def learnable_nats(pc: PlaceCells, positions: torch.Tensor) -> tuple[float, float, float]:
    """(H of the marginal target, mean H of the targets, their difference), nats, for positions (n, 2) in metres."""
    p = pc.code(positions).double()
    m = p.mean(0)

    def entropy(q: torch.Tensor) -> torch.Tensor:
        return -(q * q.clamp_min(1e-300).log()).sum(-1)

    h_marginal, h_target = entropy(m).item(), entropy(p).mean().item()
    return h_marginal, h_target, h_marginal - h_target


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--targets", default="softmax", choices=("softmax", "dos", "onehot"))
    ap.add_argument("--n-cells", type=int, default=256)
    ap.add_argument("--sigma", type=float, default=0.029, help="field width in metres, in this arena")
    ap.add_argument("--side", type=float, default=6.4, help="arena side in metres")
    ap.add_argument("--samples", type=int, default=20000)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    half = a.side / 2
    pc = PlaceCells(a.n_cells, a.sigma, [[-half, half], [-half, half]], seed=a.seed, targets=a.targets)
    g = torch.Generator().manual_seed(a.seed)
    x = torch.rand(a.samples, 2, generator=g, dtype=torch.float64).float() * a.side - half
    hm, ht, mi = learnable_nats(pc, x)
    print(f"{a.targets}, {a.n_cells} cells, sigma {a.sigma:g} m, {a.side:g} m square: H(marginal) {hm:.3f} nats, "
          f"mean H(target) {ht:.3f} nats, learnable {mi:.3f} nats")  # fmt: skip


if __name__ == "__main__":
    main()
