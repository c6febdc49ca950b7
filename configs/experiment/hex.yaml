# @package _global_
# The search's winner (docs/results.md, "The search for hexagonal grids"; configs/hparams_search/hex.yaml): fast
# trained on random 20-step windows cut from anywhere along the trajectories, each started from the pose before it,
# 50 windows per batch (fast's 1,000 steps of data per update). The windows spread the initial states over the
# arena instead of the central 2.1 m square where every trajectory starts, so the code is trained as sharply near
# the walls as in the centre.
# Measured after 8 minutes on one core (7,000-8,500 steps, physics data, seeds 0 and 1), scored on 20-step windows:
# 23 and 19 units of 256 in the strict grid class against 14 and 18 for fast; on whole trajectories 10 and 11
# against 0 and 2. Velocity input stays egocentric (the paper's); allocentric input raised the whole-trajectory
# count further but lowered the windowed one (the table in docs/results.md).
defaults:
  - fast
  - _self_

data:
  window_steps: 20
  batch_size: 50
