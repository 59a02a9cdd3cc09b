# The resolved suite (difftop bench)
name: quick
description: Smoke-scale comparison on lift_cube and push_t with state observations (1 training seed, short training, 20 evaluation episodes per cell).
tasks:
  - task: lift_cube
    observations: [state]
    demos: 50
    eval_episodes: 20
    eval_seed_start: 100000
    steps:
      {}
  - task: push_t
    observations: [state]
    demos: 50
    eval_episodes: 20
    eval_seed_start: 100000
    steps:
      bc: 2000
observations: [state]
policies:
  - name: bc
    policy: bc
    config: /work/main/baselines/configs/bc.yaml
    base: ""
    steps: 1000
    observations: []
    set: [policy.horizon=8, policy.n_action_steps=4]
    ablation: false
  - name: bc_rnn
    policy: bc_rnn
    config: /work/main/baselines/configs/bc_rnn.yaml
    base: ""
    steps: 1000
    observations: []
    set: []
    ablation: false
  - name: residual+bc
    policy: residual
    config: /work/main/baselines/configs/residual.yaml
    base: bc
    steps: 500
    observations: []
    set: []
    ablation: false
  - name: difftop+bc
    policy: difftop
    config: /work/main/policy/configs/difftop.yaml
    base: bc
    steps: 300
    observations: []
    set: []
    validation_eval:
      every_steps: 100
      episodes: 5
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
eval_split: test
eval_episodes: 20
comparisons:
  - a: difftop+bc
    b: bc
  - a: difftop+bc
    b: residual+bc
stop_after_success_steps: 0
videos: 2
checkpoint: last
validation_eval:
  every_steps: 250
  episodes: 5
validation_mean_last: 3
same_control: true
success: success_once
set: []
