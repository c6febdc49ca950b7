_target_: slgcm.training.module.GridCellModule
net:
  _target_: slgcm.model.network.GridCellNet
  # n_place and n_hd are filled in from the cell ensembles
  input_size: 3
  hidden_size: 128
  bottleneck_size: 256
  dropout: 0.5
  bottleneck_bias: false
  # Sonnet 1's LSTM adds +1 to the forget gate; PyTorch's nn.LSTM adds 0
  forget_bias: 1.0
  # pytorch (uniform) or sonnet (truncated normal)
  init: pytorch
  # none (Banino/DeepMind) or relu (non-negative linear layer, Sorscher et al.'s condition for hexagonal grids)
  bottleneck_activation: none
  # none, or relu: the linear layer reads relu(h_t), so that with bottleneck_activation=relu the whole path to the
  # scored units is non-negative
  lstm_activation: none
# L2 coefficient on the linear layer and readout weights (DeepMind's intended 1e-5 was never added to the loss)
weight_decay: 0.0
decayed: [bottleneck.weight, pc_head.weight, hd_head.weight]
# L2 coefficient on the LSTM's hidden-to-hidden weights, as λ·½‖W_hh‖² (grid-pattern-formation: 1e-4); 0: off
recurrent_l2: 0.0
# energy cost on the linear layer's activity, as λ·mean(z²) over batch, time and units; 0: off
activity_l2: 0.0
# Gaussian noise std added to [v, sin, cos] inputs during training (robustness experiments)
input_noise_std: [0.0, 0.0, 0.0]
# weights of the place and head-direction cross-entropies in the loss (DeepMind: 1, 1); DoS targets need a larger
# place weight: they allow only ~0.1 nats of gain over their marginal (docs/slgcm.md)
pc_loss_weight: 1.0
hd_loss_weight: 1.0
# training step from which the head-direction term counts (0: from the start; see docs/results.md, "The `fast` recipe")
hd_loss_start_step: 0
# decoded position = mean centre of the k most probable place cells (Sorscher: 3)
decode_k: 3
scheduler_interval: step
