_target_: lightning.pytorch.Trainer
default_root_dir: ${paths.output_dir}
# auto: a GPU when present, else the CPU
accelerator: auto
devices: auto
num_nodes: 1
strategy: auto
# 32-true, bf16-mixed (CPU with AVX512-BF16/AMX or a GPU; on other CPUs slgcm-train falls back to 32-true with a
# warning), 16-mixed (GPU)
precision: 32-true
max_steps: 100000
max_epochs: -1
# wall-clock cap as DD:HH:MM:SS (null: none); training stops at whichever of max_steps / max_time comes first.
# A run with none of max_steps, max_epochs and max_time set is refused.
max_time: null
val_check_interval: 2000
check_val_every_n_epoch: null
limit_val_batches: 8
num_sanity_val_steps: 0
log_every_n_steps: 50
# element-wise clipping of every gradient (DeepMind: 1e-5 with algorithm value); null = off
gradient_clip_val: null
gradient_clip_algorithm: value
deterministic: false
benchmark: false
enable_progress_bar: true
enable_model_summary: true
enable_checkpointing: true
# the data module splits the data between ranks itself
use_distributed_sampler: false
