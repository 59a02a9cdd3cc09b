# TD-MPC, CPU-sized, with the reference's prioritized experience replay (alpha 0.6, beta 0.4; docs/rl.md):
# rl/configs/tdmpc.yaml otherwise. On another config: --set rl.train.per.alpha=0.6 (beta defaults to 0.4).
# TD-MPC, CPU-sized (docs/rl.md): the reference's algorithm and coefficients (rl/configs/tdmpc_paper.yaml)
# with narrower networks, smaller batches and fewer MPPI samples, so that a 100k-step run fits well under
# an hour on one core. Deviations from the paper: mlp_dim 512 -> 128, batch 512 -> 128, MPPI 512 samples /
# 64 elites / 6 iterations -> 128 / 16 / 4, latent 50 -> 32 (+ proprio), schedules over 10k steps.
model:
  encoder:
    kind: auto
    latent_dim: 32
    state: {hidden_dims: [128], activation: elu}
  mlp_dim: 128
  horizon: 5
  rho: 0.5
  discount: 0.99
  consistency_coef: 2.0
  reward_coef: 0.5
  value_coef: 0.1
  min_std: 0.05
  noise_clip: 0.3
planner:
  iterations: 4
  num_samples: 128
  num_elites: 16
  mixture_coef: 0.05
  temperature: 0.5
  momentum: 0.1
  max_std: 2.0
train:
  batch_size: 128
  optimizer: {kind: adam, lr: 0.001, grad_clip_norm: 10.0}
  tau: 0.01
  target_update_every: 2
  std_schedule: {start: 0.5, end: 0.05, steps: 10000}
  horizon_schedule: {start: 1, end: 5, steps: 10000}
  per: {alpha: 0.6, beta: 0.4}   # the reference's per_alpha, per_beta
loop:
  seed_steps: 1000
  action_repeat: 2
  eval_every: 2000
  eval_episodes: 10
  checkpoint_every: 2000
  buffer_capacity: 0
