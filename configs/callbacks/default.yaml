model_checkpoint:
  _target_: slgcm.training.checkpointing.StepCheckpoint
  dirpath: ${paths.output_dir}/checkpoints
  filename: "step_{step:08d}"
  auto_insert_metric_name: false
  # last.ckpt is what ckpt_path=... resumes from
  save_last: true
  every_n_train_steps: ${trainer.val_check_interval}
  save_top_k: -1
  # always write last.ckpt itself: with the counter on, a run directory that was copied or moved and then resumed
  # wrote last-v1.ckpt instead, so an interrupted rerun restarted from the stale last.ckpt
  enable_version_counter: false
lr_monitor:
  _target_: lightning.pytorch.callbacks.LearningRateMonitor
  logging_interval: step
activation_snapshots:
  _target_: slgcm.outputs.snapshots.ActivationSnapshots
  dirpath: ${paths.output_dir}/snapshots
  # every K optimiser steps (null or 0: off); snapshots/step_XXXXXXXX.npz in the gridstats format
  every_n_steps: null
  # 1000 trajectories x 100 steps x (256 + 128) float32 units: about 156 MB per snapshot
  n_trajectories: 1000
  split: eval
