# The standard table: every task, the main policies, the observation mode that suits each task on a
# 2-core machine, 5 training seeds (docs/protocol.md rule 8), 50 evaluation episodes per cell.
#
# Budgets (docs/protocol.md rule 4): the state tasks' training lengths are where each policy's validation
# success plateaus in results/budgets (the learning curves of tasks/suites/budgets.yaml), by the rule of
# scripts/choose_budgets.py (results/budgets/budgets.md): bc 19000, diffusion 25000, residual+bc 3000,
# difftop+bc 1000 (the last two on top of the 19000-step BC; residual+diffusion and difftop+diffusion take
# the same 3000 / 1000 on top of the 25000-step Diffusion Policy). Diffusion Policy's learning rate is the
# one chosen on validation seeds by tasks/suites/tune_diffusion_lr.yaml (results/tune_diffusion_lr). At the
# per-step costs of results/budgets/timing.md this was estimated at 10-11 hours on 2 cores; measured: 9.8
# hours of cell time, about 5 hours of wall time with 2 workers (results/standard/timing.md)
# (`difftop bench --suite standard --workers 2 --resume`); see tasks/suites/README.md.
#
# Modes: every task uses state observations (Diffusion Policy's low-dimensional Push-T setting for push_t).
# peg_insertion records 1000 demonstrations (the others 100): with 100, BC is at 0/50 on validation seeds
# even with the yaw features of its state; with 1000 it reaches 0.86-0.94 over 3 training seeds
# (docs/peg_insertion_findings.md, validation seeds only). Point-cloud peg insertion is not in this table:
# the 5 mm voxel is coarser than the 4 mm clearance, and a point-cloud run at a working budget costs ~70x
# the state one.
name: standard
description: >-
  Every task, the main policies (BC, Diffusion Policy, and Residual and DiffTOP on each of them), 5 training
  seeds, 50 evaluation episodes per cell, state observations.
tasks:
  - {task: lift_cube}
  - {task: stack_cube}
  - {task: open_drawer}
  - {task: peg_insertion, demos: 1000}
  # push_t: Diffusion Policy trains 100000 steps (docs/push_t_findings.md, validation seeds: 0.10 success at
  # 25000, 0.26 at 50000, 0.30 at 100000; its base-dependent entries build on that model).
  - {task: push_t, steps: {diffusion: 100000}}
observations: [state]
seeds: [0, 1, 2, 3, 4]
demos: 100
eval_episodes: 50
videos: 2
# Evaluation during training (rule 2): the first 10 validation seeds every 1000 steps (250 for the
# Residual entries, 100 for the DiffTOP entries) and at the last step; the learning curves go to curves/,
# and the table reports the mean of each seed's last 3 evaluations beside the headline (rule 3).
validation_eval: {every_steps: 1000, episodes: 10}
validation_mean_last: 3
# Same control (docs/protocol.md rule 5): every chunked headline entry predicts 8 actions and executes 4
# per replan: DiffTOP's default (policy/configs/difftop.yaml); BC, Diffusion Policy are set to it per
# entry below (their defaults are 16 / 8), and a Residual takes its base's. The planner refuses a chunked
# non-ablation entry that differs. (DiffTOP with a 16-action chunk diverged at its default learning rate.)
same_control: true
policies:
  - {name: bc, steps: 19000, set: [policy.horizon=8, policy.n_action_steps=4]}
  # Gradient clipping at norm 1 (the shipped config has none): without it a long run at lr 3e-3 diverged
  # (push_t, step ~12000: loss 0.23 -> 5e4); healthy runs' gradient norms stay below 1.2, so it is all but
  # inactive in them (docs/push_t_findings.md).
  - {name: diffusion, steps: 25000,
     set: [policy.horizon=8, policy.n_action_steps=4, policy.train.optimizer.grad_clip_norm=1.0]}
  - {name: residual+bc, policy: residual, base: bc, steps: 3000, validation_eval: {every_steps: 250, episodes: 10}}
  - {name: difftop+bc, policy: difftop, base: bc, steps: 1000, validation_eval: {every_steps: 100, episodes: 10}}
  # The paper's X = Diffusion Policy: Residual and DiffTOP on the 25000-step Diffusion Policy, with the
  # budgets chosen for them on BC (residual 3000, DiffTOP 1000; not chosen separately on Diffusion).
  - {name: residual+diffusion, policy: residual, base: diffusion, steps: 3000,
     validation_eval: {every_steps: 250, episodes: 10}}
  - {name: difftop+diffusion, policy: difftop, base: diffusion, steps: 1000,
     validation_eval: {every_steps: 100, episodes: 10}}
  # Ablation of the replan rate (rule 5): BC and DiffTOP+BC executing all 8 actions of their chunk
  # before replanning, state tasks only.
  - {name: bc_replan8, policy: bc, steps: 19000, set: [policy.horizon=8, policy.n_action_steps=8], ablation: true,
     observations: [state]}
  - {name: difftop+bc_replan8, policy: difftop, base: bc, steps: 1000, set: [policy.n_action_steps=8],
     ablation: true, observations: [state], validation_eval: {every_steps: 100, episodes: 10}}
  # Reference rows (docs/protocol.md): the zero action and the scripted expert, untrained, on the test seeds.
  - {name: noop}
  - {name: expert}
# Paired differences of the report (a - b per training seed, on the same test seeds; apps/report.h).
comparisons:
  - {a: difftop+bc, b: bc}
  - {a: difftop+bc, b: residual+bc}
  - {a: difftop+diffusion, b: diffusion}
  - {a: difftop+diffusion, b: residual+diffusion}
