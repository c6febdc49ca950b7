# @package _global_
# The reference regime's levers at fast's learning rate and update size: ReLU on the LSTM and the linear layer,
# 20-step windows (batch 50), allocentric input and L2 1e-4 on the recurrent weights; value clipping 1e-3 kept.
data:
  window_steps: 20
  batch_size: 50
  velocity_input: allocentric
model:
  recurrent_l2: 1.0e-4
  net:
    bottleneck_activation: relu
    lstm_activation: relu
