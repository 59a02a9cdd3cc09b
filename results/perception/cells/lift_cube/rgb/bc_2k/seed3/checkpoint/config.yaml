# difftop train: the resolved run config (the task's is in task.yaml)
policy: bc
obs: rgb
task: lift_cube
demos: /work/runs/perception/demos/lift_cube-rgb-n100-a84b1077a485abc2.h5
set:
  - policy.horizon=8
  - policy.n_action_steps=4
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
  head:
    hidden_dims: [256, 256]
    activation: relu
    layer_norm: false
    output_activation: identity
    dropout: 0.0
  n_obs: 2
  horizon: 8
  n_action_steps: 4
  obs_normalizer: mean_std
  train:
    steps: 2000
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
        warmup_steps: 100
        total_steps: 2000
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
    seed: 3
    val_fraction: 0.1

