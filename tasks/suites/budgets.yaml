# Budgets from learning curves (docs/protocol.md rule 4): every Table-1 policy on the four state tasks,
# trained far longer than the standard suite, evaluated on validation seeds during training, so that
# each policy's default training length can be set where its validation success plateaus. Everything
# here is tuning, so nothing touches the test seeds: the final evaluation is on the validation range too
# (eval_split: validation). One training seed; the curves (curves/) are the result. Sized for about
# 3-4 hours of one worker (per-step costs: results/bench/train_step.md): run it with --resume across
# sittings, beside other work.
name: budgets
description: >-
  Learning curves on validation seeds for choosing training budgets: BC, BC-RNN, Diffusion Policy, IBC,
  Residual-on-BC and DiffTOP-on-BC on the four state tasks, long training, 1 seed.
tasks:
  - {task: lift_cube}
  - {task: stack_cube}
  - {task: open_drawer}
  - {task: push_t}
observations: [state]
seeds: [0]
demos: 100
eval_split: validation
eval_episodes: 20
videos: 0
validation_eval: {every_steps: 1000, episodes: 20}
validation_mean_last: 3
same_control: true
policies:
  - {name: bc, steps: 20000, set: [policy.horizon=8, policy.n_action_steps=4]}
  - {name: bc_rnn, steps: 10000}
  - {name: diffusion, steps: 30000, set: [policy.horizon=8, policy.n_action_steps=4]}
  - {name: ibc, steps: 10000}
  - {name: residual+bc, policy: residual, base: bc, steps: 5000, validation_eval: {every_steps: 500, episodes: 20}}
  - {name: difftop+bc, policy: difftop, base: bc, steps: 3000, validation_eval: {every_steps: 250, episodes: 20}}
  # Reference rows (docs/protocol.md), here on the validation seeds like everything else in this suite.
  - {name: noop}
  - {name: expert}
