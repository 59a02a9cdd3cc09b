# A deliberately small Residual policy (baselines/residual.h) on a base cell, for the runner's
# end-to-end tests (tests/apps/runner_test.cc). Not a benchmark config.
encoder:
  latent_dim: 16
  state: {hidden_dims: [32], activation: relu}
head: {hidden_dims: [32], activation: relu, output_activation: tanh}
train:
  steps: 10
  batch_size: 16
  optimizer: {kind: adamw, lr: 0.001, schedule: {kind: constant}}
  log_every: 5
  val_every: 0
  val_fraction: 0.0
