ibc
# Implicit BC (baselines/ibc.h): energy network E(o, a) = MLP([encoder features; action chunk]) -> scalar,
# trained with InfoNCE against counter-examples drawn uniformly in the action box, acting by minimizing the
# energy with derivative-free optimization (dfo) or Langevin MCMC, executed receding-horizon. Every key is
# optional (the typed struct's defaults apply); `difftop train --policy ibc` writes the resolved config
# beside the checkpoint. Encoder keys: perception/encoders.h; optimizer / schedule keys: core/nn/optim.h.
# IBC+Diffusion: baselines/configs/ibc_diffusion.yaml.
encoder:
  kind: auto            # state -> MLP, rgb -> DrQ / TD-MPC CNN, pointcloud -> PointNet
  latent_dim: 64        # features; the n_obs frames' proprioception is appended
  state: {hidden_dims: [256, 256], activation: relu}
  image: {image_size: 84, channels: 32, kernels: [3, 3, 3, 3], strides: [2, 1, 1, 1], layer_norm: true,
          tanh: true, random_shift_pad: 4}
  pointnet: {point_dims: [64, 128, 256], color: false}
energy: {hidden_dims: [256, 256], activation: relu}   # [features; chunk] -> ... -> 1
n_obs: 2                      # IBC's sequence length 2
horizon: 1                    # IBC predicts one action
n_action_steps: 1
obs_normalizer: mean_std
num_counter_examples: 256     # uniform in [-1, 1]^(horizon action_dim), per training sample
temperature: 1.0              # softmax temperature of InfoNCE and of DFO's resampling
inference: dfo                # dfo or langevin
dfo: {samples: 16384, iterations: 3, noise_scale: 0.33, noise_shrink: 0.5}
langevin: {samples: 512, iterations: 100, step_size_init: 0.1, step_size_final: 1.0e-5, step_size_power: 2.0,
           noise_scale: 1.0, delta_clip: 0.1}
seed_from_base: false         # true: IBC+X, the population starts around the base policy's chunk (--base)
base_noise_scale: 0.1         # std of that initial population around the base chunk
train:
  steps: 2000
  batch_size: 32
  optimizer:
    kind: adamw
    lr: 0.001
    weight_decay: 1.0e-6
    grad_clip_norm: 0.0
    schedule: {kind: cosine, warmup_steps: 100, total_steps: 2000}
  use_ema: false
  log_every: 50
  val_every: 500
  checkpoint_every: 0
  seed: 0
  val_fraction: 0.1
