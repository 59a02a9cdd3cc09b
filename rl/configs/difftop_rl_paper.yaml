# DiffTOP-RL at the reference TD-MPC's sizes: rl/configs/tdmpc_paper.yaml exactly (512-wide networks, latent
# 50, batch 512, prioritized replay, 512-sample MPPI for the mppi ablation), plus rl/configs/difftop_rl.yaml's
# `difftop` section with 10 LM iterations (the iterations of the paper's Theseus problem, docs/method.md).
# The paper does not state its PG batch or solver damping for RL; those are the CPU config's. GPU-sized like
# tdmpc_paper.yaml: a 100k-step run takes many hours on one CPU core. Residual offsets: derived from the
# loop's action repeat (rl/rl_config.h ResolveRlConfig).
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
difftop:
  planner: lm
  pg_loss: true
  pg_coef: 1.0
  pg_batch_size: 32
  pg_scale: q   # L_pg / max(1, mean |Q(z, pi(z))|): its size does not grow with the task's returns
  solver:
    max_iterations: 10
    damping: 1.0
    adaptive_damping: true
    step_size: 1.0
    function_tolerance: 0.0
    gradient_tolerance: 0.0
    parameter_tolerance: 0.0
    linear_solver: dense_normal_cholesky
    action_lower: -1.0
    action_upper: 1.0
  backward: {mode: implicit_gn, truncated_steps: 5, implicit_damping: 1.0}
  residual: {offset_margin: 0.5}   # reward_offset, value_offset: derived (above)
