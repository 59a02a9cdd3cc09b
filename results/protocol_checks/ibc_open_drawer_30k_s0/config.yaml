# difftop train: the resolved run config (the task's is in task.yaml)
policy: ibc
obs: state
task: open_drawer
demos: /work/runs/claims/demos/open_drawer-state-n100-8756ae83e529f35d.h5
validation_eval:
  every_steps: 2000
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
  energy:
    hidden_dims: [256, 256]
    activation: relu
    layer_norm: false
    output_activation: identity
    dropout: 0.0
  n_obs: 2
  horizon: 1
  n_action_steps: 1
  obs_normalizer: mean_std
  num_counter_examples: 256
  temperature: 1.0
  inference: dfo
  dfo:
    samples: 16384
    iterations: 3
    noise_scale: 0.33
    noise_shrink: 0.5
  langevin:
    samples: 512
    iterations: 100
    step_size_init: 0.1
    step_size_final: 1e-05
    step_size_power: 2.0
    noise_scale: 1.0
    delta_clip: 0.1
  seed_from_base: false
  base_noise_scale: 0.1
  train:
    steps: 30000
    batch_size: 32
    optimizer:
      kind: adamw
      lr: 0.001
      beta1: 0.9
      beta2: 0.999
      eps: 1e-08
      weight_decay: 1e-06
      grad_clip_norm: 0.0
      schedule:
        kind: cosine
        warmup_steps: 100
        total_steps: 30000
        min_lr_ratio: 0.0
    use_ema: false
    ema:
      warmup: true
      max_decay: 0.9999
      min_decay: 0.0
      inv_gamma: 1.0
      power: 0.75
      update_after_step: 0
    log_every: 50
    val_every: 500
    checkpoint_every: 0
    seed: 0
    val_fraction: 0.1

