# A deliberately small BC (baselines/bc.h) for the runner's end-to-end tests: a few hundred parameters
# of each layer, a handful of steps. Not a benchmark config.
encoder:
  latent_dim: 16
  state: {hidden_dims: [32], activation: relu}
head: {hidden_dims: [32], activation: relu}
n_obs: 2
horizon: 8
n_action_steps: 4
train:
  steps: 40
  batch_size: 16
  optimizer: {kind: adamw, lr: 0.001, schedule: {kind: constant}}
  log_every: 10
  val_every: 0
  val_fraction: 0.0
