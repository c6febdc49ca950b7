# @package _global_
# What `make demo` trains: the hex preset (see hex.yaml) on the small physics dataset `make demo` generates, for a
# fixed 6,000 steps, so that the same seed gives the same result on any host (docs/results.md, the demo). Sized so
# that the whole demo ends within 15 minutes on a host twice as slow as the 2-core AMD EPYC one it was measured on;
# the wall-time cap is only a guard and is not reached there. `make demo` scores it on the 20-step windows of the
# eval trajectories (WINDOW_STEPS=20 scripts/experiment.sh), as it was trained.
defaults:
  - hex
  - _self_

data:
  root: data/demo
trainer:
  max_steps: 6000
  max_time: "00:00:10:00"
callbacks:
  activation_snapshots:
    every_n_steps: 2000
