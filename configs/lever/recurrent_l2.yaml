# @package _global_
# L2 1e-4 on the LSTM's hidden-to-hidden weights (grid-pattern-formation's weight decay).
model:
  recurrent_l2: 1.0e-4
