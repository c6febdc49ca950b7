# @package _global_
# What `make demo` trains: the fast preset (see fast.yaml) on the small physics dataset `make demo` generates,
# bounded both in steps (reproducible) and in wall time (so the demo ends in time on a slow machine; the run
# records where it stopped). Snapshots every 5000 steps give a short gridness-versus-training-time curve.
defaults:
  - fast
  - _self_

data:
  root: data/demo
trainer:
  max_steps: 20000
  max_time: "00:00:09:00"
  val_check_interval: 1000
callbacks:
  activation_snapshots:
    every_n_steps: 5000
    n_trajectories: 1000
