# @package _global_
# Random 20-step windows (grid-pattern-formation's sequence length) from anywhere along the 100-step
# trajectories, so that initial states are spread over the arena; batch 50 keeps fast's 1,000 steps of data
# per update.
data:
  window_steps: 20
  batch_size: 50
