# difftop train: the resolved run config (the task's is in task.yaml)
policy: diffusion
obs: state
task: push_t
demos: /work/runs/standard/demos/push_t-state-n100-9e57d1c3604c7b9f.h5
set:
  - policy.horizon=8
  - policy.n_action_steps=4
  - policy.train.optimizer.grad_clip_norm=1.0
validation_eval:
  every_steps: 10000
  episodes: 20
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
  denoiser:
    kind: mlp
    timestep_embed_dim: 128
    mlp:
      hidden_dims: [256, 256, 256]
      activation: mish
    unet:
      down_dims: [64, 128, 256]
      kernel_size: 5
      n_groups: 8
  noise:
    num_train_timesteps: 100
    beta_schedule: squaredcos_cap_v2
    beta_start: 1e-04
    beta_end: 0.02
    clip_sample: true
    prediction_type: epsilon
  n_obs: 2
  horizon: 8
  n_action_steps: 4
  obs_normalizer: mean_std
  num_inference_steps: 10
  eta: 0.0
  train:
    steps: 400000
    batch_size: 64
    optimizer:
      kind: adamw
      lr: 0.003
      beta1: 0.95
      beta2: 0.999
      eps: 1e-08
      weight_decay: 1e-06
      grad_clip_norm: 1.0
      schedule:
        kind: cosine
        warmup_steps: 500
        total_steps: 400000
        min_lr_ratio: 0.0
    use_ema: true
    ema:
      warmup: true
      max_decay: 0.9999
      min_decay: 0.0
      inv_gamma: 1.0
      power: 0.75
      update_after_step: 0
    log_every: 50
    val_every: 2000
    checkpoint_every: 0
    seed: 0
    val_fraction: 0.1

