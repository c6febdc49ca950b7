# @package _global_
# Place-cell width 0.20 m (in the 6.4 m arena) with about 1.5 centres per σ²: 40.96 m² × 1.5 / 0.04 m² = 1,536.
cells:
  place:
    sigma_m: 0.20
    n_cells: 1536
