# @package _global_
# What `make demo` trains: the fast preset (see fast.yaml) on the small physics dataset `make demo` generates,
# bounded both in steps (reproducible: 16k steps; the median spacing is at a third of the side by about 10k,
# docs/results.md) and in wall time (so the demo ends in time on a slower machine; the checkpoint records where it
# stopped). Run by hand, it snapshots every 4000 steps for a short gridness-versus-training-time curve
# (scripts/gridness_curve.py); `make demo` goes through scripts/experiment.sh, which snapshots only the untrained
# network (one of the nulls; the other is the target null written by the export).
defaults:
  - fast
  - _self_

data:
  root: data/demo
trainer:
  max_steps: 16000
  max_time: "00:00:10:00"
callbacks:
  activation_snapshots:
    every_n_steps: 4000
