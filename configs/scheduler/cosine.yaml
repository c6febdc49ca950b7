# Cosine decay over the whole run, stepped every optimiser step.
_target_: torch.optim.lr_scheduler.CosineAnnealingLR
_partial_: true
T_max: ${trainer.max_steps}
eta_min: 0.0
