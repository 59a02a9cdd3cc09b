# The RL smoke suite (apps/suite.h "RL suites", docs/rl.md): TD-MPC and DiffTOP-RL on reach from states,
# 2 seeds, 4000 environment steps each (1000 random seed steps, then 1500 updates), the final agent on 10
# test seeds. Measured cost of a TD-MPC reach cell (results/rl: 11.8 s per 1000 environment steps, two runs
# side by side on the 2 shared cores): ~50 s; a DiffTOP-RL cell at up to 5x that: ~4 min; the suite with
# `--workers 2`: ~5 min. A smoke test of the RL runner and report, not a result to quote (at 4000 steps
# TD-MPC is just past the ~0.9 success it reaches on reach: docs/rl.md). tests/apps/rl_suite_test.cc runs
# its TD-MPC entry with tiny networks and steps.
name: rl_quick
description: >-
  RL smoke suite: TD-MPC and DiffTOP-RL on reach (state), 2 seeds, 4000 environment steps, the final agent
  evaluated on 10 test seeds.
rl:
  report_steps: [2000, 4000]
tasks:
  - {task: reach}
observations: [state]
seeds: [0, 1]
eval_episodes: 10
policies:
  - {name: tdmpc, steps: 4000}
  - {name: difftop_rl, steps: 4000}
