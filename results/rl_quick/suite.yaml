# The resolved suite (difftop bench)
name: rl_quick
description: "RL smoke suite: TD-MPC and DiffTOP-RL on reach (state), 2 seeds, 4000 environment steps, the final agent evaluated on 10 test seeds."
tasks:
  - task: reach
    observations: [state]
    eval_episodes: 10
    steps:
      {}
observations: [state]
policies:
  - name: tdmpc
    policy: tdmpc
    config: /work/main/rl/configs/tdmpc.yaml
    base: ""
    steps: 4000
    observations: []
    tasks: []
    set: []
    ablation: false
  - name: difftop_rl
    policy: difftop_rl
    config: /work/main/rl/configs/difftop_rl.yaml
    base: ""
    steps: 4000
    observations: []
    tasks: []
    set: []
    ablation: false
seeds: [0, 1]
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
set: []
rl:
  report_steps: [2000, 4000]
