# The runner's test suite (tests/apps/runner_test.cc): lift_cube with state observations, a tiny BC and
# a second entry of the same kind, two training seeds, a few demonstrations and evaluation episodes.
# Runs in seconds; only registered policies (bc).
name: tiny
description: Runner test suite (lift_cube, state, tiny BC; seconds).
tasks:
  - {task: lift_cube}
observations: [state]
seeds: [0, 1]
demos: 4
eval_episodes: 3
videos: 1
policies:
  - {name: bc, config: bc_tiny.yaml}
  - {name: bc_short, policy: bc, config: bc_tiny.yaml, steps: 20}
# Evaluation during training on 2 validation seeds at steps 20 and 40 (bc) and 20 (bc_short): curves/.
validation_eval: {every_steps: 20, episodes: 2}
