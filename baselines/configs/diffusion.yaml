# Diffusion Policy (baselines/diffusion.h): DDPM over a chunk of `horizon` normalized actions conditioned on
# the encoded window of n_obs observations (encoder and denoiser trained end to end), sampled with DDIM at
# test time, executed receding-horizon (n_action_steps per prediction), acting with the EMA weights.
# Every key is optional (the typed struct's defaults apply); `difftop train --policy diffusion` writes the
# resolved config beside the checkpoint. Encoder keys: perception/encoders.h; denoiser keys:
# baselines/denoisers.h; noise keys: baselines/diffusion_schedule.h; optimizer / schedule / EMA keys:
# core/nn/optim.h.
encoder:
  kind: auto            # state -> MLP, rgb -> DrQ / TD-MPC CNN, pointcloud -> PointNet
  latent_dim: 64        # features; the n_obs frames' proprioception is appended
  state: {hidden_dims: [256, 256], activation: relu}
  image: {image_size: 84, channels: 32, kernels: [3, 3, 3, 3], strides: [2, 1, 1, 1], layer_norm: true,
          tanh: true, random_shift_pad: 4}
  pointnet: {point_dims: [64, 128, 256], color: false}
denoiser:
  kind: mlp             # mlp: FiLM-conditioned MLP; unet: Chi et al.'s 1-D temporal-conv U-Net with FiLM
  timestep_embed_dim: 128                       # sinusoidal embedding -> Linear 4x -> Mish -> Linear
  mlp: {hidden_dims: [256, 256, 256], activation: mish}
  unet: {down_dims: [64, 128, 256], kernel_size: 5, n_groups: 8}   # reference: [256, 512, 1024]
noise:
  num_train_timesteps: 100
  beta_schedule: squaredcos_cap_v2   # or linear (beta_start .. beta_end)
  clip_sample: true                  # clip the predicted clean chunk to [-1, 1] at every DDIM step
  prediction_type: epsilon           # or sample
n_obs: 2
horizon: 16
n_action_steps: 8
obs_normalizer: mean_std
num_inference_steps: 10              # DDIM steps at test time (100 = every training step)
eta: 0.0                             # DDIM eta (0: deterministic given the initial noise)
train:
  steps: 20000                       # about 2.5 min on one core for lift_cube state
  batch_size: 64
  optimizer:
    kind: adamw
    lr: 3.0e-3                       # chosen on validation seeds: tasks/suites/tune_diffusion_lr.yaml (docs/protocol.md rule 1)
    beta1: 0.95
    beta2: 0.999
    weight_decay: 1.0e-6
    grad_clip_norm: 0.0
    schedule: {kind: cosine, warmup_steps: 500, total_steps: 20000}
  use_ema: true
  ema: {warmup: true, max_decay: 0.9999, min_decay: 0.0, inv_gamma: 1.0, power: 0.75, update_after_step: 0}
  log_every: 50
  val_every: 2000
  checkpoint_every: 0
  seed: 0
  val_fraction: 0.1
