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
name: perception
description: >-
  BC under rgb and point-cloud observations on lift_cube and open_drawer (5 training seeds, 5000 steps,
  50 test episodes per cell).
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
  - {name: noop}
  - {name: expert}
