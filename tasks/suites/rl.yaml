# The RL suite (issue 16; apps/suite.h "RL suites", docs/rl.md): TD-MPC against DiffTOP-RL from states on
# reach, cartpole_swingup, reacher_easy, reacher_hard and lift_cube, 5 seeds per cell, the CPU-sized configs
# (rl/configs/<agent>.yaml) with DMC's action repeats on the control tasks (8 for cartpole, 4 for reacher,
# as the TD-MPC authors' runs and results/rl). The table: return and success on validation seeds at 10k,
# 25k, 50k and 100k environment steps (the loop's evaluations, every 2500 steps here: learning-curve points)
# and the final agent's return and success on 10 test seeds of each task (docs/protocol.md rule 1).
#
# Budget (at most ~10 h on 2 cores, `difftop bench --suite rl --workers 2`). Measured TD-MPC wall time per
# 1000 environment steps with two runs side by side on the 2 shared cores (results/rl: the train logs'
# wall_s; evaluations included): reach 11.8 s (action repeat 2), cartpole_swingup 4.45 s (8), reacher_easy
# 10.4 s (4); lift_cube 1.1x reach (a side-by-side pair of 4000-step runs: 114 s against 106 s wall, 24.3 s
# against 21.4 s of CPU); reacher_hard as reacher_easy. Per TD-MPC seed: reach 20k 3.9 min + cartpole 100k
# 7.4 + reacher_easy 100k 17.4 + reacher_hard 50k 8.7 + lift_cube 50k 10.8 = 48 min; 5 seeds = 4.0 h of
# worker time. DiffTOP-RL's cost per step, measured on cartpole_swingup (results/rl, 100k steps, the
# shipped pg_scale q with pg_coef 1): 973 s of wall time against TD-MPC's 445 s (k = 2.2; LM 0.35 ms per
# action and 37.5 ms per update, against MPPI's 4.7 ms and 11.1 ms; both runs beside other work, so upper
# bounds), so the suite takes about 4.0 (1 + 2.2) / 2 = 6.4 h of wall time on 2 workers (k = 4 would give
# 10 h). With pg_scale none and pg_coef 0.1 (the earlier default) updates took 130 ms (k = 3.9).
# DiffTOP-RL's residual offsets are derived from each cell's action repeat (rl/rl_config.h ResolveRlConfig:
# 2/200 on reach and lift_cube, 4/400 on the reachers, 8/800 on cartpole).
name: rl
description: >-
  TD-MPC vs DiffTOP-RL from states on reach, cartpole_swingup, reacher_easy, reacher_hard and lift_cube,
  5 seeds, CPU-sized configs; return and success at 10k/25k/50k/100k environment steps (validation seeds)
  and the final agent's on 10 test seeds.
rl:
  report_steps: [10000, 25000, 50000, 100000]
tasks:
  - {task: reach, steps: {tdmpc: 20000, difftop_rl: 20000}}
  - {task: cartpole_swingup, set: [rl.loop.action_repeat=8]}
  - {task: reacher_easy, set: [rl.loop.action_repeat=4]}
  - {task: reacher_hard, set: [rl.loop.action_repeat=4], steps: {tdmpc: 50000, difftop_rl: 50000}}
  - {task: lift_cube, steps: {tdmpc: 50000, difftop_rl: 50000}}
observations: [state]
# Every 2500 steps (the configs' 2000 does not divide 25k): fewer evaluations than the measured runs made.
set: [rl.loop.eval_every=2500]
seeds: [0, 1, 2, 3, 4]
eval_episodes: 10
policies:
  - {name: tdmpc, steps: 100000}
  - {name: difftop_rl, steps: 100000}
