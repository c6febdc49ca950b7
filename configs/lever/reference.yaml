# @package _global_
# grid-pattern-formation's regime: Adam 1e-4, batch 200, 20-step windows, L2 1e-4 on the recurrent weights, no
# clipping, allocentric input, ReLU on the LSTM and the linear layer (its RNN is a ReLU RNN; ours stays an LSTM).
data:
  window_steps: 20
  batch_size: 200
  velocity_input: allocentric
optim:
  lr: 1.0e-4
model:
  recurrent_l2: 1.0e-4
  net:
    bottleneck_activation: relu
    lstm_activation: relu
trainer:
  gradient_clip_val: null
