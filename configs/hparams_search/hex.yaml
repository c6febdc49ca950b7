# @package _global_
# The search for hexagonal grid units (issue 15; docs/results.md, "The search for hexagonal grids"): one Hydra
# multirun over the levers of configs/lever/, each one change against the fast preset, trained for the same wall
# time on one core each, as many at once as there are cores (joblib). Run through scripts/search.sh, which then exports, scores and
# tabulates every job; its objective is the number of linear units in gridstats' strict grid class (above all
# three nulls, six clean peaks), printed by scripts/results_table.py.
#
#   slgcm-train -m hparams_search=hex experiment=fast data.root=DATA
#   slgcm-train -m hparams_search=hex experiment=fast data.root=DATA lever=relu_lstm,windows seed=1
defaults:
  - override /trainer: cpu
  # joblib runs as many jobs at once as there are cores (n_jobs -1), one core each (scripts/search.sh sets
  # OMP_NUM_THREADS=1); hydra.launcher.n_jobs=N for fewer, hydra/launcher=basic for one after another
  - override /hydra/launcher: joblib

trainer:
  # the same wall time for every lever (their steps differ: the table gives them); the steps bound is only a bound
  max_time: "00:00:08:00"
  max_steps: 1000000
  enable_progress_bar: false
callbacks:
  model_checkpoint:
    # last.ckpt and one checkpoint per 10k steps are enough for a search
    every_n_train_steps: 10000
  activation_snapshots:
    # only the untrained network (step 0), one of the three nulls
    every_n_steps: 1000000000
    n_trajectories: 1000

hydra:
  mode: MULTIRUN
  sweep:
    dir: runs/search/hex
    subdir: ${hydra:runtime.choices.lever}-s${seed}
  sweeper:
    params:
      lever: fast,relu_bottleneck,relu_lstm,windows,allocentric,recurrent_l2,activity_l2,sigma_020,sigma_025,sigma_035,bottleneck_512,nonneg_windows,banino_lstm,reference,windows_allocentric
      seed: "0"
