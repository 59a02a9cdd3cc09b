model:
  encoder:
    kind: auto
    latent_dim: 32
    cameras: []
    state:
      hidden_dims: [128]
      activation: elu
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
  mlp_dim: 128
  horizon: 5
  rho: 0.5
  discount: 0.99
  consistency_coef: 2.0
  reward_coef: 0.5
  value_coef: 0.1
  min_std: 0.05
  noise_clip: 0.3
planner:
  iterations: 4
  num_samples: 128
  num_elites: 16
  mixture_coef: 0.05
  temperature: 0.5
  momentum: 0.1
  max_std: 2.0
train:
  batch_size: 128
  optimizer:
    kind: adam
    lr: 0.001
    beta1: 0.9
    beta2: 0.999
    eps: 1e-08
    weight_decay: 0.0
    grad_clip_norm: 10.0
    schedule:
      kind: constant
      warmup_steps: 0
      total_steps: 0
      min_lr_ratio: 0.0
  tau: 0.01
  target_update_every: 2
  std_schedule:
    start: 0.5
    end: 0.05
    steps: 10000
  horizon_schedule:
    start: 1.0
    end: 5.0
    steps: 10000
  per:
    alpha: 0.0
    beta: 0.4
loop:
  seed_steps: 1000
  action_repeat: 4
  eval_every: 2500
  eval_episodes: 10
  checkpoint_every: 2000
  buffer_capacity: 0
difftop:
  planner: lm
  pg_loss: false
  pg_coef: 1.0
  pg_batch_size: 32
  pg_scale: q
  solver:
    max_iterations: 5
    damping: 1.0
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
    implicit_damping: 1.0
  residual:
    reward_offset: 4.0
    value_offset: 400.0
    offset_margin: 0.5
