# BC from images and point clouds under the protocol (docs/protocol.md): the issue's level for the
# perception modes (lift_cube and open_drawer, rgb and pointcloud: BC >= 0.90 on test seeds), 5 training
# seeds, 50 test episodes per cell, learning curves on validation seeds.
#
# Budget: 5000 steps, the largest of BC's validation plateaus on these two tasks from state (4000 on
# lift_cube, 5000 on open_drawer; results/budgets/budgets.md); no curve chose it for rgb or point clouds,
# so this run's curves (curves/) show whether BC was still rising there. At the per-step costs of
# results/bench/train_step.md (about 0.2 s per batch-64 step on one core for either encoder; 0.3-0.46 s
# in suites sharing the machine) this is about 4-5 hours on 2 cores
# (`difftop bench --suite perception --workers 2 --resume`; tasks/suites/README.md).
#
# bc_2k (lift_cube only): the budget chosen on validation seeds after the 5000-step run. On lift_cube
# the mean validation success over the 10 seeds of both modes is 1.00 at 1000 steps and 0.99 at 2000,
# then 0.81, 0.87 and 0.79 at 3000-5000 (rgb 0.88 at 5000, point clouds 0.70), while the
# demonstrations' validation loss keeps falling: BC from images and point clouds overfits 100
# demonstrations of 27 steps. Single-seed checks on the worst seed (point clouds, seed 4; 20 validation
# episodes; results/protocol_checks): an EMA of the weights falls the same way (0.95 at 2000, 0.50 at
# 5000); 300 demonstrations hold 0.95-1.00 from 1500 to 3500 steps, then fall to 0.70; 2000 steps end at 0.95.
# scripts/choose_budgets.py's rule (3-evaluation smoothing) cannot choose below 3000 on evaluations
# every 1000 steps, so 2000 is chosen by reading the curves, not by the rule; bc_2k evaluates every
# 250 steps so that its own curves show the plateau. open_drawer keeps 5000 (its validation success
# ends at 1.00 on every seed of both modes; rgb is at 0.9-1.0 throughout).
name: perception
description: >-
  BC under rgb and point-cloud observations on lift_cube and open_drawer (5 training seeds, 5000 steps,
  50 test episodes per cell), and on lift_cube BC at 2000 steps, the budget its validation curves chose.
tasks:
  - {task: lift_cube}
  - {task: open_drawer}
observations: [rgb, pointcloud]
seeds: [0, 1, 2, 3, 4]
demos: 100
eval_episodes: 50
videos: 1
validation_eval: {every_steps: 1000, episodes: 10}
validation_mean_last: 3
same_control: true
policies:
  - {name: bc, steps: 5000, set: [policy.horizon=8, policy.n_action_steps=4]}
  - {name: bc_2k, policy: bc, steps: 2000, set: [policy.horizon=8, policy.n_action_steps=4], tasks: [lift_cube],
     validation_eval: {every_steps: 250, episodes: 10}}
  - {name: noop}
  - {name: expert}
comparisons:
  - {a: bc_2k, b: bc}
