# Difference-of-softmaxes place-cell targets (Sorscher et al.; NFL's hexagonal-grid recipe: 512 cells, sigma 0.12 m
# in a 2.2 m box, surround scale 2).
defaults:
  - gaussian
  - _self_
place:
  n_cells: 512
  sigma_m: 0.12
  sigma_ref_side_m: 2.2
  targets: dos
