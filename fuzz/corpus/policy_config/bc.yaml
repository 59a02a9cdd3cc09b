bc
# Behaviour cloning (baselines/bc.h): encoder + MLP head -> a chunk of `horizon` normalized actions, MSE to
# the demonstrated chunk, executed receding-horizon (n_action_steps per prediction). Every key is optional
# (the typed struct's defaults apply); `difftop train --policy bc` writes the resolved config beside the
# checkpoint. Encoder keys: perception/encoders.h; optimizer / schedule / EMA keys: core/nn/optim.h.
encoder:
  kind: auto            # state -> MLP, rgb -> DrQ / TD-MPC CNN, pointcloud -> PointNet
  latent_dim: 64        # features; the n_obs frames' proprioception is appended
  state: {hidden_dims: [256, 256], activation: relu}
  image: {image_size: 84, channels: 32, kernels: [3, 3, 3, 3], strides: [2, 1, 1, 1], layer_norm: true,
          tanh: true, random_shift_pad: 4}
  pointnet: {point_dims: [64, 128, 256], color: false}
head: {hidden_dims: [256, 256], activation: relu}
n_obs: 2
horizon: 16
n_action_steps: 8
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
