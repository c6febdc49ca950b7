# @package _global_
# The fast recipe (fast.yaml), then head-direction units as well: 20k steps on the place loss alone, then 10k more
# with the head-direction loss added at weight 0.01 (docs/results.md, "The `fast` recipe"). Added from the start, even at
# 1/50 of the place loss, it stops the difference-of-softmaxes place loss from being learned; added at weight 1 after
# 20k steps it wipes the place code out (decoding 173 cm). At 0.01 after 20k steps (physics data, 3 seeds) the
# spacing stays at a third of the side and 150-193 of the 256 units become head-direction-like.
defaults:
  - fast
  - _self_

model:
  hd_loss_weight: 0.01
  hd_loss_start_step: 20000
trainer:
  max_steps: 30000
