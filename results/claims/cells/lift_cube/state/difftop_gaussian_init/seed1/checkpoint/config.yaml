# difftop train: the resolved run config (the task's is in task.yaml)
policy: difftop
obs: state
task: lift_cube
demos: /work/runs/claims/demos/lift_cube-state-n100-ae5e8bfe4d6721a8.h5
set:
  - policy.model.magnitude_weight=0
validation_eval:
  every_steps: 250
  episodes: 10
config:
  encoder:
    kind: auto
    latent_dim: 64
    cameras: []
    state:
      hidden_dims: [256, 256]
      activation: relu
      layer_norm: false
    image:
      image_size: 84
      channels: 32
      kernels: [3, 3, 3, 3]
      strides: [2, 1, 1, 1]
      layer_norm: true
      tanh: true
      random_shift_pad: 4
    pointnet:
      point_dims: [64, 128, 256]
      color: false
      layer_norm: false
      tanh: false
  model:
    form: vector
    latent_dim: 76
    action_dim: 5
    horizon: 8
    cvae_dim: 0
    residual_dim: 16
    dynamics:
      hidden_dims: [256, 256]
      activation: elu
      layer_norm: false
      output_activation: identity
      dropout: 0.0
    residual_dynamics: true
    cost:
      hidden_dims: [128]
      activation: elu
      layer_norm: false
      output_activation: identity
      dropout: 0.0
    cost_init_scale: 0.01
    gamma: 1.0
    terminal_cost: true
    smoothness_weight: 0.0
    magnitude_weight: 0.0
    magnitude_reference: zero
    scalar_offset: 1000.0
  n_obs: 2
  n_action_steps: 4
  init: gaussian
  init_std: 1.0
  solver:
    max_iterations: 10
    damping: 0.01
    adaptive_damping: true
    step_size: 1.0
    function_tolerance: 0.0
    gradient_tolerance: 0.0
    parameter_tolerance: 0.0
    linear_solver: dense_normal_cholesky
    action_lower: -1.0
    action_upper: 1.0
  backward:
    mode: implicit_gn
    truncated_steps: 5
    implicit_damping: 0.001
  posterior:
    hidden_dims: [256, 256]
    activation: relu
    layer_norm: false
    output_activation: identity
    dropout: 0.0
  test_latent: sample
  w_bc: 1.0
  w_dyn: 1.0
  w_kl: 0.001
  dyn_discount: 0.9
  dyn_steps: 3
  threads: 0
  obs_normalizer: mean_std
  train:
    steps: 5000
    batch_size: 64
    optimizer:
      kind: adamw
      lr: 0.001
      beta1: 0.9
      beta2: 0.999
      eps: 1e-08
      weight_decay: 1e-06
      grad_clip_norm: 10.0
      schedule:
        kind: cosine
        warmup_steps: 50
        total_steps: 5000
        min_lr_ratio: 0.0
    use_ema: false
    ema:
      warmup: true
      max_decay: 0.9999
      min_decay: 0.0
      inv_gamma: 1.0
      power: 0.75
      update_after_step: 0
    log_every: 25
    val_every: 250
    checkpoint_every: 0
    seed: 1
    val_fraction: 0.1

