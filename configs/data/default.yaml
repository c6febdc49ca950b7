_target_: slgcm.data.datamodule.TrajectoryDataModule
# Dataset directory written by trajgen (datasets/FORMAT.md); `make demo` writes data/demo.
root: data/demo
# Trajectories per optimiser step and per DDP rank (DeepMind: 10).
batch_size: 10
eval_batch_size: 500
# auto: load a split into memory if smaller than memory_limit_mb, else stream it shard by shard.
mode: auto
memory_limit_mb: 1024
# 0 is fastest on small machines: reading is ~100x faster than training.
num_workers: 0
# Shards mixed in one shuffle buffer when streaming.
shuffle_shards: 2
# ego_vel (clean) or odom_ego_vel (noisy odometry) when the dataset has it.
velocity_field: ego_vel
# Check each shard's sha256 against the manifest as it is loaded (about 0.9 ms per MB); false skips it for speed.
# Values are checked either way: finite, and positions inside the arena.
verify: true
seed: ${seed}
train_split: train
eval_split: eval
max_train_trajectories: null
max_eval_trajectories: null
# Train on one random window of K steps per trajectory and epoch (1 <= K <= T; the initial pose is the pose just
# before the window); null: whole trajectories. Evaluation and export always use whole trajectories.
window_steps: null
# Network input per step: egocentric ([v, sin w dt, cos w dt], 3 inputs, the paper's), allocentric
# ([v cos hd, v sin hd], 2) or egocentric+heading (the 3 plus [cos hd, sin hd], 5); hd = target_hd of the step.
# model.net.input_size follows it.
velocity_input: egocentric
