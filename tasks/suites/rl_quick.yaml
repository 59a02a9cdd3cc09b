# The RL smoke suite (apps/suite.h "RL suites", docs/rl.md): TD-MPC and DiffTOP-RL on reach from states,
# 2 seeds, 4000 environment steps each (1000 random seed steps; 2000 updates at action repeat 2), the final
# agent on 10 test seeds. Cost: a TD-MPC reach cell takes ~50 s at results/rl's 11.8 s per 1000 environment
# steps (two runs side by side on the 2 shared cores); a DiffTOP-RL cell at k times that; the suite with
# `--workers 2` about 50 (1 + k) s, under 10 minutes while k <= 10. Measured here: the TD-MPC entry alone
# (its 2 cells, --workers 2) 2m03s of wall time at a load average of ~10 (update_ms 41 against the 15 of the
# quieter results/rl runs). A smoke test of the RL runner and report, not a result to quote (TD-MPC reaches
# ~0.9 success on reach by 4000 steps: docs/rl.md). tests/apps/rl_suite_test.cc runs its TD-MPC entry with
# tiny networks and steps.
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
