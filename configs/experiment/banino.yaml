# @package _global_
# DeepMind's published defaults (google-deepmind/grid-cells train.py, Table 1 of Banino et al. 2018):
# 256 Gaussian place cells with sigma 0.01 m in a 2.2 m box (scaled here to the dataset's arena), 12 HD cells
# with kappa 20, LSTM 128, linear layer 256 without bias, dropout 0.5, TF1 RMSProp lr 1e-5 momentum 0.9,
# element-wise gradient clipping at 1e-5, batch 10, 1e6 updates, Sonnet's forget bias +1 and initialisation.
defaults:
  - override /optim: rmsprop_tf
  - override /cells: gaussian

data:
  batch_size: 10
cells:
  place:
    n_cells: 256
    sigma_m: 0.01
    sigma_ref_side_m: 2.2
    targets: softmax
  head_direction:
    n_cells: 12
    kappa: 20.0
model:
  net:
    hidden_size: 128
    bottleneck_size: 256
    dropout: 0.5
    bottleneck_bias: false
    forget_bias: 1.0
    init: sonnet
  # intended 1e-5 but never added to the loss in the released code; set 1.0e-5 for the paper's intent
  weight_decay: 0.0
optim:
  lr: 1.0e-5
  momentum: 0.9
trainer:
  max_steps: 1000000
  gradient_clip_val: 1.0e-5
  gradient_clip_algorithm: value
  # DeepMind scored every 2 epochs of 1000 steps
  val_check_interval: 2000
