# @package _global_
# The Banino-style LSTM run in grid-pattern-formation's history (../shared/research/grid-recipes.md): 256 Gaussian
# place cells of σ 0.1 m per 2.2 m (0.29 m in the 6.4 m arena; random centres, not a lattice), LSTM 128, linear
# 512 with bias, dropout 0.5, Adam 1e-3, batch 100, element-wise clipping 1e-5, L2 1e-5 on the output layers,
# the head-direction loss on.
defaults:
  - override /cells: gaussian
cells:
  place:
    n_cells: 256
    sigma_m: 0.1
    sigma_ref_side_m: 2.2
data:
  batch_size: 100
model:
  hd_loss_weight: 1.0
  weight_decay: 1.0e-5
  net:
    bottleneck_size: 512
    bottleneck_bias: true
    dropout: 0.5
trainer:
  gradient_clip_val: 1.0e-5
