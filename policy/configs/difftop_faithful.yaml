# DiffTOP in the form of the released DiffTORI code (docs/method.md): the IL cost is a single scalar
# residual 1000 - G(z_0, A, c) that scores the whole 4-step chunk with no dynamics model (LM on it is
# normalized gradient ascent on G), a CVAE latent of 64, 100 LM iterations with step 3e-5 and fixed
# damping 0.01, the backward truncated to the last 5 steps, loss 3000 * MSE + 10 * KL. Differences from
# the released code, stated: per-sample problems (the released code couples 128 samples through one
# residual), Ceres LM (a step is taken only if it lowers the cost, as Ceres' ratio test requires), and the
# shared encoders of this project.
encoder:
  kind: auto
  latent_dim: 64
  state: {hidden_dims: [256, 256], activation: relu}
  image: {image_size: 84, channels: 32, kernels: [3, 3, 3, 3], strides: [2, 1, 1, 1], layer_norm: true,
          tanh: true, random_shift_pad: 4}
  pointnet: {point_dims: [64, 128, 256], color: false}
model:
  form: scalar_chunk
  horizon: 4
  cvae_dim: 64
  cost: {hidden_dims: [256, 256], activation: relu}
  scalar_offset: 1000.0
  magnitude_weight: 0.0     # the released code has no anchor and no magnitude term
  cost_init_scale: 1.0
n_obs: 2
n_action_steps: 4
init: base
solver:
  max_iterations: 100
  step_size: 3.0e-5
  damping: 0.01
  adaptive_damping: false
backward:
  mode: truncated
  truncated_steps: 5
posterior: {hidden_dims: [256, 256], activation: relu}
test_latent: sample
w_bc: 3000.0
w_dyn: 0.0
w_kl: 10.0
threads: 0                # 0: the process's compute threads (--threads); bit-identical for any number
train:
  steps: 1000
  batch_size: 64
  optimizer:
    kind: adamw
    lr: 0.0001
    weight_decay: 1.0e-6
    grad_clip_norm: 10.0
    schedule: {kind: cosine, warmup_steps: 50, total_steps: 1000}
  log_every: 25
  val_every: 250
  seed: 0
  val_fraction: 0.1
