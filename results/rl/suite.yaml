# The resolved suite (difftop bench)
name: rl
description: TD-MPC vs DiffTOP-RL from states on reach, cartpole_swingup, reacher_easy, reacher_hard and lift_cube, 5 seeds, CPU-sized configs; return and success at 10k/25k/50k/100k environment steps (validation seeds) and the final agent's on 10 test seeds.
tasks:
  - task: reach
    observations: [state]
    eval_episodes: 10
    steps:
      difftop_rl: 20000
      tdmpc: 20000
  - task: cartpole_swingup
    observations: [state]
    eval_episodes: 10
    steps:
      {}
    set: [rl.loop.action_repeat=8]
  - task: reacher_easy
    observations: [state]
    eval_episodes: 10
    steps:
      {}
    set: [rl.loop.action_repeat=4]
  - task: reacher_hard
    observations: [state]
    eval_episodes: 10
    steps:
      difftop_rl: 50000
      tdmpc: 50000
    set: [rl.loop.action_repeat=4]
  - task: lift_cube
    observations: [state]
    eval_episodes: 10
    steps:
      difftop_rl: 50000
      tdmpc: 50000
observations: [state]
policies:
  - name: tdmpc
    policy: tdmpc
    config: /work/main/rl/configs/tdmpc.yaml
    base: ""
    steps: 100000
    observations: []
    tasks: []
    set: []
    ablation: false
  - name: difftop_rl
    policy: difftop_rl
    config: /work/main/rl/configs/difftop_rl.yaml
    base: ""
    steps: 100000
    observations: []
    tasks: []
    set: []
    ablation: false
seeds: [0, 1, 2, 3, 4]
eval_split: test
eval_episodes: 10
comparisons:
  []
stop_after_success_steps: 0
videos: 2
checkpoint: last
validation_eval:
  every_steps: 0
  episodes: 10
validation_mean_last: 3
same_control: false
success: success_once
set: [rl.loop.eval_every=2500]
rl:
  report_steps: [10000, 25000, 50000, 100000]
