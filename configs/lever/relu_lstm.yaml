# @package _global_
# Non-negativity throughout: ReLU on the LSTM output as well as on the linear layer, so the whole path to the
# scored units is non-negative.
model:
  net:
    bottleneck_activation: relu
    lstm_activation: relu
