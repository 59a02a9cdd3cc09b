# Ablation of DiffTOP-RL (docs/rl.md "How the authors' code applies the PG loss"): rl/configs/difftop_rl.yaml with
# the PG loss trained as the DiffTORI authors' code trains it: once per collected episode, on its states, by an
# Adam of its own (pg_schedule: episode; clip pg_grad_clip_norm, default 100). Everything else unchanged.
# DiffTOP-RL, CPU-sized (docs/rl.md): rl/configs/tdmpc.yaml's model, losses, training and loop exactly (so the
# comparison with TD-MPC is fair), plus the `difftop` section: Levenberg-Marquardt planning over the return
# (rl/return_residual.h) and the policy-gradient loss -min(Q1, Q2)(z_0, a*_0) through the solver
# (rl/difftop_rl.h). The `planner` section (MPPI) is used only with difftop.planner: mppi (the ablation).
# Residual offsets left out: derived from the loop (every task's reward is in [0, 1] per control step, so a
# transition earns at most action_repeat and a value at most action_repeat / (1 - discount): 2 and 200 here,
# 8 and 800 at cartpole's action repeat 8); the run's config.yaml records them.
# The PG loss is scaled by the critic's magnitude (pg_scale q, pg_coef 1) since 2026-12-24: on cartpole's
# returns of hundreds, pg_scale none with pg_coef 0.1 let it dominate the model's gradient (docs/rl.md); the
# earlier reach runs in results/rl were made with none and 0.1 (their config.yaml says so).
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
loop:
  seed_steps: 1000
  action_repeat: 2
  eval_every: 2000
  eval_episodes: 10
  checkpoint_every: 2000
  buffer_capacity: 0
difftop:
  planner: lm
  pg_loss: true
  pg_schedule: episode
  pg_coef: 1.0
  pg_batch_size: 32
  pg_scale: q   # L_pg / max(1, mean |Q(z, pi(z))|): its size does not grow with the task's returns
  solver:
    max_iterations: 5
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
