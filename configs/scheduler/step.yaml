# Multiply the learning rate by gamma every step_size optimiser steps.
_target_: torch.optim.lr_scheduler.StepLR
_partial_: true
step_size: 10000
gamma: 0.5
