# DiffTOP on a BC-RNN base (the paper's DiffTOP+BC-RNN row): policy/configs/difftop.yaml with a horizon of
# one. BC-RNN is recurrent and predicts one action per step (baselines/bc_rnn.h), so DiffTOP optimizes
# that single action (its cost is f(z_0, a_0) plus the terminal cost of z_1 = d(z_0, a_0)) and re-plans
# every step, querying the base exactly once per step as a recurrent base needs. Train with
# `difftop train --policy difftop --config policy/configs/difftop_bc_rnn.yaml --base <bc_rnn checkpoint>`.
encoder:
  kind: auto
  latent_dim: 64
  state: {hidden_dims: [256, 256], activation: relu}
  image: {image_size: 84, channels: 32, kernels: [3, 3, 3, 3], strides: [2, 1, 1, 1], layer_norm: true,
          tanh: true, random_shift_pad: 4}
  pointnet: {point_dims: [64, 128, 256], color: false}
model:
  form: vector
  horizon: 1              # H: BC-RNN's one action per step
  cvae_dim: 0             # > 0 adds the CVAE latent c (posterior in training, prior N(0, I) at test time)
  residual_dim: 16        # residuals per step of the learned cost f(z_k, a_k, c)
  dynamics: {hidden_dims: [256, 256], activation: elu}
  residual_dynamics: true
  cost: {hidden_dims: [128], activation: elu}
  gamma: 1.0
  terminal_cost: true
  smoothness_weight: 0.0
  magnitude_weight: 0.0
n_obs: 2
n_action_steps: 1         # re-plan every step
init: base                # base | zero | gaussian (the paper's initialization ablation)
solver:
  max_iterations: 10
  damping: 0.01
  adaptive_damping: true
backward:
  mode: implicit_gn       # implicit_gn | implicit_exact | unroll | truncated
  implicit_damping: 1.0e-3
w_bc: 1.0
w_dyn: 1.0
w_kl: 1.0e-3
dyn_discount: 0.9
threads: 2                # problems of a batch solved in parallel (identical to serial)
obs_normalizer: mean_std
train:
  steps: 1000
  batch_size: 64
  optimizer:
    kind: adamw
    lr: 0.001
    weight_decay: 1.0e-6
    grad_clip_norm: 10.0
    schedule: {kind: cosine, warmup_steps: 50, total_steps: 1000}
  log_every: 25
  val_every: 250
  seed: 0
  val_fraction: 0.1
