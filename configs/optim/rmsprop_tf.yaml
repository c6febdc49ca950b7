# TF1 RMSProp (DeepMind's optimiser): eps inside the sqrt, mean square initialised to 1. Pair it with
# trainer.gradient_clip_val=1e-5 trainer.gradient_clip_algorithm=value (element-wise clipping of every gradient).
_target_: slgcm.model.optim.TFRMSProp
_partial_: true
lr: 1.0e-5
decay: 0.9
momentum: 0.9
eps: 1.0e-10
initial_ms: 1.0
