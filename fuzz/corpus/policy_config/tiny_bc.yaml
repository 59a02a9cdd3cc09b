bc
encoder:
  kind: auto
  latent_dim: 4
  state: {hidden_dims: [4], activation: relu}
head: {hidden_dims: [4], activation: relu}
n_obs: 1
horizon: 2
n_action_steps: 1
train:
  steps: 2
  batch_size: 4
  use_ema: false
  val_every: 0
