# @package _global_
# Place-cell width 0.25 m with about 1.5 centres per σ²: 40.96 m² × 1.5 / 0.0625 m² ≈ 983.
cells:
  place:
    sigma_m: 0.25
    n_cells: 983
