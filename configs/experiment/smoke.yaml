# @package _global_
# A few seconds on a CPU, used by the tests: a tiny network, 20 optimiser steps, one small evaluation.
defaults:
  - override /logger: csv
  - override /trainer: cpu

data:
  batch_size: 8
  eval_batch_size: 16
  mode: memory
cells:
  place:
    n_cells: 32
  head_direction:
    n_cells: 8
model:
  net:
    hidden_size: 16
    bottleneck_size: 32
trainer:
  max_steps: 20
  val_check_interval: 10
  limit_val_batches: 1
  log_every_n_steps: 5
  enable_progress_bar: false
  enable_model_summary: false
callbacks:
  activation_snapshots:
    every_n_steps: 10
    n_trajectories: 16
