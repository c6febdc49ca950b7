# @package _global_
# An energy cost on the non-negative linear layer: λ·mean(z²) with λ = 1e-3, and the ReLU that makes it a
# sparsity pressure rather than a shrinkage toward zero of signed units.
model:
  activity_l2: 1.0e-3
  net:
    bottleneck_activation: relu
