# @package _global_
# Place-cell width 0.35 m with about 1.5 centres per σ²: 40.96 m² × 1.5 / 0.1225 m² ≈ 502.
cells:
  place:
    sigma_m: 0.35
    n_cells: 502
