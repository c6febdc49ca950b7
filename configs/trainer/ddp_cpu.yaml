# DDP ranks on one CPU machine (gloo). Lightning gives each rank cores / devices threads when OMP_NUM_THREADS is
# unset; set devices to the number of cores for one thread per rank. The LSTM's small matrix products split badly
# over the threads of one process: on 2 cores, two ranks of one thread trained 1.13-1.39x as fast as one process of
# two threads at global batches of 512-1,024, 0.89-1.27x at 256 and only 0.70-0.97x at 10-128
# (docs/benchmarks-history.md), so this is for large batches. data.batch_size is per rank (data.batch_size=256 trains on a
# global batch of 512). bf16-mixed needs
# bf16 LSTM kernels (AVX512-BF16 or AMX): elsewhere slgcm-train falls back to 32-true with one warning line.
defaults:
  - default
accelerator: cpu
devices: 2
num_nodes: 1
strategy: ddp
precision: bf16-mixed
