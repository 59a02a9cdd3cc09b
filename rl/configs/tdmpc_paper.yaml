# TD-MPC at the reference's sizes (Hansen et al. 2022, nicklashansen/tdmpc cfgs/default.yaml): 512-wide
# networks, batch 512, 512 MPPI samples over 6 iterations. GPU-sized: on one CPU core a 100k-step run takes
# many hours (docs/rl.md); rl/configs/tdmpc.yaml is the CPU-sized default.
model:
  encoder:
    kind: auto                 # state -> MLP (enc_dim 256), rgb -> CNN
    latent_dim: 50             # the latent is these features + proprio (6)
    state: {hidden_dims: [256], activation: elu}
  mlp_dim: 512
  horizon: 5
  rho: 0.5
  discount: 0.99
  consistency_coef: 2.0
  reward_coef: 0.5
  value_coef: 0.1
  min_std: 0.05
  noise_clip: 0.3
planner:
  iterations: 6
  num_samples: 512
  num_elites: 64
  mixture_coef: 0.05
  temperature: 0.5
  momentum: 0.1
  max_std: 2.0
train:
  batch_size: 512
  optimizer: {kind: adam, lr: 0.001, grad_clip_norm: 10.0}
  tau: 0.01
  target_update_every: 2
  std_schedule: {start: 0.5, end: 0.05, steps: 25000}
  horizon_schedule: {start: 1, end: 5, steps: 25000}
  per: {alpha: 0.6, beta: 0.4}   # prioritized experience replay (per_alpha, per_beta)
loop:
  seed_steps: 5000
  action_repeat: 2
  eval_every: 10000
  eval_episodes: 10
  checkpoint_every: 10000
  buffer_capacity: 0
