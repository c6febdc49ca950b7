# @package _global_
# The 2025 study: LSTM 128, linear layer 256, dropout 0.5, 124 epochs over trajgen's physics dataset.
# Its optimiser and cell settings are not in our sources; they are taken from DeepMind's defaults (banino preset),
# so only the epoch budget and the dataset differ from `experiment=banino`.
defaults:
  - banino
  - _self_

data:
  # trajgen's 100k physics reference dataset (relative to the launch directory; override with data.root=DIR)
  root: data/husky-physics-100k
trainer:
  max_steps: -1
  max_epochs: 124
