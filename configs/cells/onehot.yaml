# Hard targets: the nearest place-cell centre (DeepMind's `voronoi` option).
defaults:
  - gaussian
  - _self_
place:
  targets: onehot
