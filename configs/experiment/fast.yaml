# @package _global_
# The recipe that gives multi-field grid-like linear units soonest on a 2-core CPU (docs/slgcm.md, "How fast was
# chosen"; docs/results.md): difference-of-softmaxes place targets (Sorscher et al.) of width 0.30 m in the 6.4 m
# arena, trained on the place loss alone, without dropout; Adam lr 1e-3, value clipping 1e-3, batch 10.
# Measured at 20k steps (5 runs, 3 seeds; about 15 min of training on one core): median spacing 0.32-0.33 of the
# side on physics and kinematic data, 8-11 % of the 256 units above both the untrained network and random mixtures
# of the targets.
# Why no head-direction loss: with it, even weighted 1/50 of the place loss, the DoS place loss does not move
# (its targets leave only about 0.1 nats to learn, and the head-direction gradient sets Adam's step size).
# For head-direction units as well, use experiment=fast_hd (the HD loss added, small, after 20k steps); for the
# Gaussian recipe (box-scale patterns), experiment=fast_gaussian.
defaults:
  - override /optim: adam
  - override /cells: dos

data:
  batch_size: 10
cells:
  place:
    n_cells: 512
    # 0.30 m in the 6.4 m arena, scaled by side / 6.4 in another arena; the pattern spacing follows it
    # (0.35 m gave 0.38-0.43 of the side)
    sigma_m: 0.30
    sigma_ref_side_m: 6.4
optim:
  lr: 1.0e-3
model:
  hd_loss_weight: 0.0
  net:
    forget_bias: 1.0
    dropout: 0.0
trainer:
  max_steps: 20000
  gradient_clip_val: 1.0e-3
  gradient_clip_algorithm: value
  val_check_interval: 1000
  # 2 batches of 500 = 1,000 eval trajectories per validation
  limit_val_batches: 2
callbacks:
  activation_snapshots:
    # 1000 trajectories x 100 steps x 256 units is 100 MB of float32 per snapshot
    every_n_steps: 5000
    n_trajectories: 1000
