# @package _global_
# The two levers that raised the objective, together: 20-step windows (batch 50) and allocentric velocity input.
data:
  window_steps: 20
  batch_size: 50
  velocity_input: allocentric
