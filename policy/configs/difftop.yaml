# DiffTOP (policy/difftop_policy.h): the action chunk is the solution of a trajectory optimization over a
# learned latent dynamics model and a learned cost, solved with Ceres Levenberg-Marquardt from the chunk
# of a frozen base policy (init: base; train with --base <checkpoint>), trained end to end through the
# solver. This is the default, "better-posed" form of docs/method.md: vector residuals per step,
# per-sample problems, hard box bounds. policy/configs/difftop_faithful.yaml is the released code's form.
# Every key is optional (the typed struct's defaults apply); the resolved config is stored beside the
# checkpoint.
encoder:
  kind: auto
  latent_dim: 64
  state: {hidden_dims: [256, 256], activation: relu}
  image: {image_size: 84, channels: 32, kernels: [3, 3, 3, 3], strides: [2, 1, 1, 1], layer_norm: true,
          tanh: true, random_shift_pad: 4}
  pointnet: {point_dims: [64, 128, 256], color: false}
model:
  form: vector
  horizon: 8              # H: the optimized chunk; the base policy's chunk must be at least as long
  cvae_dim: 0             # > 0 adds the CVAE latent c (posterior in training, prior N(0, I) at test time)
  residual_dim: 16        # residuals per step of the learned cost f(z_k, a_k, c)
  dynamics: {hidden_dims: [256, 256], activation: elu}
  residual_dynamics: true
  cost: {hidden_dims: [128], activation: elu}
  gamma: 1.0
  terminal_cost: true
  smoothness_weight: 0.0
  # Anchor: the residual magnitude_weight * (a_k - a_init_k) keeps the optimum near the initializer's
  # chunk, and cost_init_scale starts the learned cost nearly flat, so DiffTOP starts at its base policy
  # and training refines it (without them the first solves move far from a good base: measured on
  # lift_cube, the BC term of the loss started at 1.15 instead of the base's 0.02; README).
  magnitude_weight: 1.0
  magnitude_reference: init   # zero | init
  cost_init_scale: 0.01
n_obs: 2
n_action_steps: 4         # receding horizon: execute 4 of the 8 optimized actions, then re-plan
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
dyn_steps: 3             # latent consistency over the first 3 steps (bounds the cost of encoding future images)
threads: 0                # threads solving the problems of a batch: 0 = the process's compute threads
                          # (--threads), n = exactly n; results are bit-identical for any number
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
