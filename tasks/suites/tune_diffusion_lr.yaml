# Diffusion Policy's learning rate, chosen on validation seeds (docs/protocol.md rule 1). Issue 15's audit
# found that baselines/configs/diffusion.yaml's lr (1e-3) had been chosen on the old evaluation seeds,
# which are today's test seeds; this suite re-chooses it where the protocol allows: the reference's
# 1e-4 (diffusion_policy's default), 3e-4, 1e-3, 3e-3 and 1e-2 (3e-3, then 1e-2, added when the grid's
# edge came out best), on the two
# pick-and-place state tasks (lift_cube, stack_cube), two training seeds, the standard suite's control
# (8 predicted / 4 executed),
# evaluated on validation seeds during training and at the end (eval_split: validation). The choice:
# the lr whose mean over tasks and seeds of the last 3 in-training validation evaluations is highest
# (the `validation, last 3` column), ties to the faster rise in curves/. About 2 hours of one worker.
name: tune_diffusion_lr
description: >-
  Diffusion Policy learning rate 1e-4 / 3e-4 / 1e-3 / 3e-3 / 1e-2 on lift_cube and stack_cube (state), 12000 steps,
  2 seeds, validation seeds only.
tasks:
  - {task: lift_cube}
  - {task: stack_cube}
observations: [state]
seeds: [0, 1]
demos: 100
eval_split: validation
eval_episodes: 20
videos: 0
validation_eval: {every_steps: 1000, episodes: 20}
validation_mean_last: 3
same_control: true
policies:
  - {name: diffusion_lr1e-4, policy: diffusion, steps: 12000,
     set: [policy.horizon=8, policy.n_action_steps=4, policy.train.optimizer.lr=1.0e-4]}
  - {name: diffusion_lr3e-4, policy: diffusion, steps: 12000,
     set: [policy.horizon=8, policy.n_action_steps=4, policy.train.optimizer.lr=3.0e-4]}
  - {name: diffusion_lr1e-3, policy: diffusion, steps: 12000,
     set: [policy.horizon=8, policy.n_action_steps=4, policy.train.optimizer.lr=1.0e-3]}
  - {name: diffusion_lr3e-3, policy: diffusion, steps: 12000,
     set: [policy.horizon=8, policy.n_action_steps=4, policy.train.optimizer.lr=3.0e-3]}
  - {name: diffusion_lr1e-2, policy: diffusion, steps: 12000,
     set: [policy.horizon=8, policy.n_action_steps=4, policy.train.optimizer.lr=1.0e-2]}
  # Reference rows (docs/protocol.md), on the validation seeds like everything else in this suite.
  - {name: noop}
  - {name: expert}
