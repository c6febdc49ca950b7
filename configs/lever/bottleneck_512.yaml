# @package _global_
# A linear layer of 512 units instead of 256.
model:
  net:
    bottleneck_size: 512
