# @package _global_
# Allocentric velocity input [v cos θ, v sin θ] (grid-pattern-formation's), θ the recorded heading.
data:
  velocity_input: allocentric
