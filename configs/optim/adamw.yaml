_target_: torch.optim.AdamW
_partial_: true
lr: 1.0e-3
betas: [0.9, 0.999]
eps: 1.0e-8
# decoupled decay on every parameter; use model.weight_decay for L2 on chosen weights only
weight_decay: 1.0e-5
foreach: true
