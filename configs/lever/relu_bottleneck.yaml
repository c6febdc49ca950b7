# @package _global_
# Non-negativity, the first step: ReLU on the 256-unit linear layer (Sorscher et al. 2019).
model:
  net:
    bottleneck_activation: relu
