residual
# Residual policy (baselines/residual.h): a frozen base policy (`difftop train --policy residual --base
# <checkpoint dir>`: bc or bc_rnn) plus an MLP on [own encoder features; base chunk] whose output delta
# corrects the base: action = clip(clip(base) + scale * delta). The head's last layer starts at zero, so
# the untrained policy acts exactly like its base. n_obs, horizon and n_action_steps are the base's. The
# base's chunks for the training windows are computed once, before the first step. Every key is optional
# (the typed struct's defaults apply). Encoder keys: perception/encoders.h; optimizer keys: core/nn/optim.h.
encoder:
  kind: auto            # state -> MLP, rgb -> DrQ / TD-MPC CNN, pointcloud -> PointNet
  latent_dim: 64
  state: {hidden_dims: [256, 256], activation: relu}
  image: {image_size: 84, channels: 32, kernels: [3, 3, 3, 3], strides: [2, 1, 1, 1], layer_norm: true,
          tanh: true, random_shift_pad: 4}
  pointnet: {point_dims: [64, 128, 256], color: false}
head: {hidden_dims: [256, 256], activation: relu, output_activation: tanh}   # delta in [-1, 1]
scale: 0.5              # largest correction per action component (normalized actions in [-1, 1])
obs_normalizer: mean_std
train:
  steps: 3000
  batch_size: 64
  optimizer:
    kind: adamw
    lr: 0.001
    weight_decay: 1.0e-6
    grad_clip_norm: 10.0
    schedule: {kind: cosine, warmup_steps: 100, total_steps: 3000}
  use_ema: false
  log_every: 50
  val_every: 500
  checkpoint_every: 0
  seed: 0
  val_fraction: 0.1
