# DiffTOP-RL's ablations (issue 16, docs/rl.md "DiffTOP-RL"): on the two DMC tasks, TD-MPC, DiffTOP-RL and
# DiffTOP-RL's two switches, 5 seeds each, from states, the CPU-sized configs with DMC's action repeats:
#   difftop_rl_no_pg  LM planning without the policy-gradient loss (rl/configs/difftop_rl_no_pg.yaml): does
#                     the PG loss through the solver matter, or only planning by LM?
#   difftop_rl_mppi   MPPI acting with the PG-trained model (rl/configs/difftop_rl_mppi.yaml): does the model
#                     the PG loss trains help TD-MPC's own planner?
#   difftop_rl_pg_episode  the PG loss on the DiffTORI authors' schedule (rl/configs/difftop_rl_pg_episode.yaml:
#                     one step of its own Adam per collected episode instead of a term in every update;
#                     added 2026-12-24 after the cartpole half had run, docs/rl.md).
# The tdmpc and difftop_rl cells are tasks/suites/rl.yaml's (same task overrides, steps, evaluation and
# configs: the same fingerprints), so a finished rl run seeds this one: copy its cells/<task>/state/tdmpc
# and .../difftop_rl directories into this suite's --out before `--resume`.
#
# Budget of the two ablation entries (measured per-step costs, results/rl and docs/rl.md, both beside other
# work): no_pg acts by LM (0.4 ms) and updates as TD-MPC (11 ms), so it costs about TD-MPC's time: 7.4 min
# (cartpole 100k) + 17.4 min (reacher_easy 100k) per seed; mppi acts by MPPI (4.7 ms) and updates with the
# PG loss (37.5 ms), about 2.7x TD-MPC's: 67 min per seed. 5 seeds: about 7.6 h of worker time, 3.8 h of
# wall time on 2 workers, on top of the shared cells. pg_episode acts by LM and updates as TD-MPC, plus one
# PG step per episode (cartpole, 30k steps: 40 s against the shipped DiffTOP-RL's 80 s): about no_pg's time,
# 25 min per seed, 2 h of worker time for 5 seeds.
name: rl_ablations
description: >-
  DiffTOP-RL's ablations on cartpole_swingup and reacher_easy (state, 100k steps, DMC action repeats):
  TD-MPC, DiffTOP-RL, DiffTOP-RL without the PG loss, MPPI acting with the PG-trained model, and the PG
  loss on the authors' schedule (once per episode); 5 seeds.
rl:
  report_steps: [10000, 25000, 50000, 100000]
tasks:
  - {task: cartpole_swingup, set: [rl.loop.action_repeat=8]}
  - {task: reacher_easy, set: [rl.loop.action_repeat=4]}
observations: [state]
set: [rl.loop.eval_every=2500]
seeds: [0, 1, 2, 3, 4]
eval_episodes: 10
policies:
  - {name: tdmpc, steps: 100000}
  - {name: difftop_rl, steps: 100000}
  - {name: difftop_rl_no_pg, policy: difftop_rl, config: rl/configs/difftop_rl_no_pg.yaml, steps: 100000}
  - {name: difftop_rl_mppi, policy: difftop_rl, config: rl/configs/difftop_rl_mppi.yaml, steps: 100000}
  - {name: difftop_rl_pg_episode, policy: difftop_rl, config: rl/configs/difftop_rl_pg_episode.yaml, steps: 100000}
