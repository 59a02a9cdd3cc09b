# The resolved suite (difftop bench)
name: faithful
description: DiffTOP's default (vector residuals) and released-code (scalar chunk) forms on the same BC base, lift_cube and push_t, state observations (1 seed, 300 DiffTOP steps, 20 evaluation episodes).
tasks:
  - task: lift_cube
    observations: [state]
    demos: 100
    eval_episodes: 20
    eval_seed_start: 100000
    steps:
      {}
  - task: push_t
    observations: [state]
    demos: 100
    eval_episodes: 20
    eval_seed_start: 100000
    steps:
      {}
observations: [state]
policies:
  - name: bc
    policy: bc
    config: /work/main/baselines/configs/bc.yaml
    base: ""
    steps: 2000
    observations: []
  - name: difftop+bc
    policy: difftop
    config: /work/main/policy/configs/difftop.yaml
    base: bc
    steps: 300
    observations: []
  - name: difftop_faithful+bc
    policy: difftop
    config: /work/main/policy/configs/difftop_faithful.yaml
    base: bc
    steps: 300
    observations: []
seeds: [0]
demos: 100
eval_episodes: 20
stop_after_success_steps: 0
videos: 1
checkpoint: last
success: success_once
