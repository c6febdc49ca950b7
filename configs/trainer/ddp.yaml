# Several GPUs or nodes: one process per device, each rank reads its own part of the data.
defaults:
  - default
accelerator: gpu
devices: -1
num_nodes: 1
strategy: ddp
precision: bf16-mixed
sync_batchnorm: false
