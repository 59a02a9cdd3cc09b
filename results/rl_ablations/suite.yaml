# The resolved suite (difftop bench)
name: rl_ablations
description: "DiffTOP-RL's ablations on cartpole_swingup and reacher_easy (state, 100k steps, DMC action repeats): TD-MPC, DiffTOP-RL, DiffTOP-RL without the PG loss, MPPI acting with the PG-trained model, and the PG loss on the authors' schedule (once per episode); 5 seeds."
tasks:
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
  - name: difftop_rl_no_pg
    policy: difftop_rl
    config: /work/main/rl/configs/difftop_rl_no_pg.yaml
    base: ""
    steps: 100000
    observations: []
    tasks: []
    set: []
    ablation: false
  - name: difftop_rl_mppi
    policy: difftop_rl
    config: /work/main/rl/configs/difftop_rl_mppi.yaml
    base: ""
    steps: 100000
    observations: []
    tasks: []
    set: []
    ablation: false
  - name: difftop_rl_pg_episode
    policy: difftop_rl
    config: /work/main/rl/configs/difftop_rl_pg_episode.yaml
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
