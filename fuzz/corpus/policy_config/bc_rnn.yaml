bc_rnn
# BC-RNN (baselines/bc_rnn.h, robomimic's BC_RNN): the encoder on every frame, stacked GRUs over windows of
# seq_len steps, and a head predicting each step's action (MSE, or a Gaussian mixture with gmm.enabled).
# Trained with truncated backprop through time over seq_len-step windows from a zero hidden state; acting
# keeps the hidden state across steps and resets it every seq_len steps (robomimic's rollout). Every key
# is optional (the typed struct's defaults apply); `difftop train --policy bc_rnn` writes the resolved
# config beside the checkpoint. Encoder keys: perception/encoders.h; optimizer keys: core/nn/optim.h.
# robomimic's defaults, for reference: LSTM 2 x 400, seq 10, no hidden head layer, lr 1e-4, batch 100,
# GMM off (5 modes, min_std 1e-4 when on). Here a GRU, and lr / batch / steps sized to train on 100 lift_cube
# demos in about two minutes on one core.
encoder:
  kind: auto            # state -> MLP, rgb -> DrQ / TD-MPC CNN, pointcloud -> PointNet (one frame each)
  latent_dim: 64        # features; the frame's proprioception is appended
  state: {hidden_dims: [256, 256], activation: relu}
  image: {image_size: 84, channels: 32, kernels: [3, 3, 3, 3], strides: [2, 1, 1, 1], layer_norm: true,
          tanh: true, random_shift_pad: 4}
  pointnet: {point_dims: [64, 128, 256], color: false}
rnn: {hidden_dim: 400, num_layers: 2}  # robomimic: 2 x 400 (an LSTM there)
head: {hidden_dims: [], activation: relu}
gmm:
  enabled: false
  modes: 5
  min_std: 1.0e-4
  test_action: mode     # mode (most likely component's mean) | sample_mean | sample (seeded by Reset)
seq_len: 10
obs_normalizer: mean_std
train:
  steps: 3000
  batch_size: 32        # windows of seq_len steps (320 frames)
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
