# Gaussian place cells (Eq. 1) and von Mises head-direction cells (Eq. 2). The arena comes from the dataset.
place:
  _target_: slgcm.model.cells.PlaceCells
  n_cells: 256
  # field width (m); with sigma_ref_side_m set it is given for a box of that side and scaled to the arena
  sigma_m: 0.05
  sigma_ref_side_m: null
  targets: softmax
  surround_scale: 2.0
  seed: ${seed}
head_direction:
  _target_: slgcm.model.cells.HeadDirectionCells
  n_cells: 12
  kappa: 20.0
  seed: ${seed}
