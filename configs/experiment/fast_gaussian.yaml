# @package _global_
# The Gaussian-target recipe, `fast` before the difference-of-softmaxes one: the most grid-like linear units
# soonest on a 2-core CPU, but box-scale ones (docs/slgcm.md, "How fast was chosen"), plus head-direction units; `fast` is now the recipe that
# gives multi-field patterns (fast.yaml).
# Adam lr 1e-3, value clipping 1e-3, batch 10 (emergence is limited by updates, not samples), Gaussian place
# cells with DeepMind's 0.01 m width in a 2.2 m box scaled to the arena, 12 HD cells, snapshots for gridness
# curves. Chosen in a 2.2 m box (pilot.md), then measured on trajgen's 6.4 m datasets (docs/slgcm.md, docs/results.md):
# grid-like units within minutes, but box-scale (spacing ~0.5-0.8 of the side), not multi-field grids.
defaults:
  - override /optim: adam
  - override /cells: gaussian

data:
  batch_size: 10
cells:
  place:
    n_cells: 256
    sigma_m: 0.01
    sigma_ref_side_m: 2.2
optim:
  lr: 1.0e-3
model:
  net:
    forget_bias: 1.0
trainer:
  # 50k steps: the median spacing shrinks until about 50k and then settles (0.59, 0.49, 0.48 of the side at 20k, 50k,
  # 100k; docs/results.md); at the 68 steps/s measured on 2 idle cores (make demo) that is about 12 min
  max_steps: 50000
  gradient_clip_val: 1.0e-3
  gradient_clip_algorithm: value
  val_check_interval: 1000
  # 2 batches of 500 = 1,000 eval trajectories per validation: 8 took 8-12 s each here, against about 15 s for
  # 1,000 training steps on 2 threads
  limit_val_batches: 2
callbacks:
  activation_snapshots:
    # 1000 trajectories x 100 steps x 256 units is 100 MB of float32 per snapshot
    every_n_steps: 5000
    n_trajectories: 1000
