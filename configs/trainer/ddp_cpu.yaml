# Two DDP ranks on one CPU machine (gloo), one thread each: small LSTM matrix products split badly over two
# threads of one process and well over two processes (docs/benchmarks.md). data.batch_size is per rank, so
# data.batch_size=32 trains on a global batch of 64. Set devices to the number of cores; bf16-mixed needs
# AVX512-BF16 or AMX (trainer.precision=32-true otherwise).
defaults:
  - default
accelerator: cpu
devices: 2
num_nodes: 1
strategy: ddp
precision: bf16-mixed
