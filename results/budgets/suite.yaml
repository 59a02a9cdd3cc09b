# The resolved suite (difftop bench)
name: budgets
description: "Learning curves on validation seeds for choosing training budgets: BC, BC-RNN, Diffusion Policy, IBC, Residual-on-BC and DiffTOP-on-BC on the four state tasks, long training, 1 seed."
tasks:
  - task: lift_cube
    observations: [state]
    demos: 100
    eval_episodes: 20
    eval_seed_start: 50000
    steps:
      {}
  - task: stack_cube
    observations: [state]
    demos: 100
    eval_episodes: 20
    eval_seed_start: 50000
    steps:
      {}
  - task: open_drawer
    observations: [state]
    demos: 100
    eval_episodes: 20
    eval_seed_start: 50000
    steps:
      {}
  - task: push_t
    observations: [state]
    demos: 100
    eval_episodes: 20
    eval_seed_start: 50000
    steps:
      {}
observations: [state]
policies:
  - name: bc
    policy: bc
    config: /work/main/baselines/configs/bc.yaml
    base: ""
    steps: 20000
    observations: []
    set: [policy.horizon=8, policy.n_action_steps=4]
    ablation: false
  - name: bc_rnn
    policy: bc_rnn
    config: /work/main/baselines/configs/bc_rnn.yaml
    base: ""
    steps: 10000
    observations: []
    set: []
    ablation: false
  - name: diffusion
    policy: diffusion
    config: /work/main/baselines/configs/diffusion.yaml
    base: ""
    steps: 30000
    observations: []
    set: [policy.horizon=8, policy.n_action_steps=4]
    ablation: false
  - name: ibc
    policy: ibc
    config: /work/main/baselines/configs/ibc.yaml
    base: ""
    steps: 10000
    observations: []
    set: []
    ablation: false
  - name: residual+bc
    policy: residual
    config: /work/main/baselines/configs/residual.yaml
    base: bc
    steps: 5000
    observations: []
    set: []
    validation_eval:
      every_steps: 500
      episodes: 20
    ablation: false
  - name: difftop+bc
    policy: difftop
    config: /work/main/policy/configs/difftop.yaml
    base: bc
    steps: 3000
    observations: []
    set: []
    validation_eval:
      every_steps: 250
      episodes: 20
    ablation: false
  - name: noop
    policy: noop
    config: ""
    base: ""
    observations: []
    set: []
    ablation: false
  - name: expert
    policy: expert
    config: ""
    base: ""
    observations: []
    set: []
    ablation: false
seeds: [0]
demos: 100
eval_split: validation
eval_episodes: 20
comparisons:
  []
stop_after_success_steps: 0
videos: 0
checkpoint: last
validation_eval:
  every_steps: 1000
  episodes: 20
validation_mean_last: 3
same_control: true
success: success_once
set: []
