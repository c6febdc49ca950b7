_target_: torch.optim.Adam
_partial_: true
lr: 1.0e-3
betas: [0.9, 0.999]
eps: 1.0e-8
weight_decay: 0.0
# multi-tensor update (one kernel per operation for all parameters), faster on CPUs too
foreach: true
