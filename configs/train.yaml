# Main config of `slgcm-train`. Compose order follows the lightning-hydra-template; later entries override earlier.
defaults:
  - _self_
  - data: default
  - cells: gaussian
  - model: lstm
  - optim: adam
  - scheduler: none
  - trainer: default
  - logger: default
  - callbacks: default
  - paths: default
  - hydra: default
  # a preset from configs/experiment/ (smoke, fast, paper, banino); it may override anything above
  - experiment: null
  # one lever of a search, applied on top of the preset (configs/lever/; the issue-15 search: hparams_search=hex)
  - lever: null
  # a sweep's settings (configs/hparams_search/; hex: the levers of configs/lever/ as one Hydra multirun)
  - hparams_search: null

# Seed of everything (data order, cell centres, weights, dropout). Always an integer, recorded in every output.
seed: 0
# Resume: path of a checkpoint written by a previous run (its last.ckpt continues where it stopped).
ckpt_path: null
# Metric returned to Hydra sweepers (e.g. Optuna); also the checkpoint monitor.
optimized_metric: val/pos_err_cm
# Run the eval split once after training with the last weights.
validate_after_fit: true
# Flush float32 subnormals (< 1.2e-38) to zero on the CPU, as TensorFlow does by default: arithmetic on them is
# 30-50 times slower on x86, and the place-cell codes make them (slgcm.training.runtime, docs/slgcm.md).
flush_denormal: true
