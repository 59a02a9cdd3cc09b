# The Slurm launcher's end-to-end test suite (scripts/slurm_test.sh): lift_cube with state
# observations, a base and a dependent on it, a cell that fails on purpose, a longer cell (for killing a
# running job) and a reference row. Seconds per cell; only registered policies.
name: cluster
description: Launcher test suite (lift_cube, state; a base, a dependent, a failing cell; seconds).
tasks:
  - {task: lift_cube}
observations: [state]
seeds: [0]
demos: 4
eval_episodes: 3
videos: 0
policies:
  - {name: bc, config: bc_tiny.yaml}
  - {name: residual+bc, policy: residual, base: bc, config: residual_tiny.yaml}
  - {name: broken, policy: bc, base: bc, config: bc_tiny.yaml}  # fails on purpose: bc takes no base
  - {name: bc_long, policy: bc, config: bc_tiny.yaml, steps: 400000}
  - {name: noop}
