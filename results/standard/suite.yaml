# The resolved suite (difftop bench)
name: standard
description: Every task, the main policies (BC, Diffusion Policy, and Residual and DiffTOP on each of them), 5 training seeds, 50 evaluation episodes per cell, state observations.
tasks:
  - task: lift_cube
    observations: [state]
    demos: 100
    eval_episodes: 50
    eval_seed_start: 100000
    steps:
      {}
  - task: stack_cube
    observations: [state]
    demos: 100
    eval_episodes: 50
    eval_seed_start: 100000
    steps:
      {}
  - task: open_drawer
    observations: [state]
    demos: 100
    eval_episodes: 50
    eval_seed_start: 100000
    steps:
      {}
  - task: peg_insertion
    observations: [state]
    demos: 1000
    eval_episodes: 50
    eval_seed_start: 100000
    steps:
      {}
  - task: push_t
    observations: [state]
    demos: 100
    eval_episodes: 50
    eval_seed_start: 100000
    steps:
      diffusion: 100000
observations: [state]
policies:
  - name: bc
    policy: bc
    config: /work/main/baselines/configs/bc.yaml
    base: ""
    steps: 19000
    observations: []
    set: [policy.horizon=8, policy.n_action_steps=4]
    ablation: false
  - name: diffusion
    policy: diffusion
    config: /work/main/baselines/configs/diffusion.yaml
    base: ""
    steps: 25000
    observations: []
    set: [policy.horizon=8, policy.n_action_steps=4, policy.train.optimizer.grad_clip_norm=1.0]
    ablation: false
  - name: residual+bc
    policy: residual
    config: /work/main/baselines/configs/residual.yaml
    base: bc
    steps: 3000
    observations: []
    set: []
    validation_eval:
      every_steps: 250
      episodes: 10
    ablation: false
  - name: difftop+bc
    policy: difftop
    config: /work/main/policy/configs/difftop.yaml
    base: bc
    steps: 1000
    observations: []
    set: []
    validation_eval:
      every_steps: 100
      episodes: 10
    ablation: false
  - name: residual+diffusion
    policy: residual
    config: /work/main/baselines/configs/residual.yaml
    base: diffusion
    steps: 3000
    observations: []
    set: []
    validation_eval:
      every_steps: 250
      episodes: 10
    ablation: false
  - name: difftop+diffusion
    policy: difftop
    config: /work/main/policy/configs/difftop.yaml
    base: diffusion
    steps: 1000
    observations: []
    set: []
    validation_eval:
      every_steps: 100
      episodes: 10
    ablation: false
  - name: bc_replan8
    policy: bc
    config: /work/main/baselines/configs/bc.yaml
    base: ""
    steps: 19000
    observations: [state]
    set: [policy.horizon=8, policy.n_action_steps=8]
    ablation: true
  - name: difftop+bc_replan8
    policy: difftop
    config: /work/main/policy/configs/difftop.yaml
    base: bc
    steps: 1000
    observations: [state]
    set: [policy.n_action_steps=8]
    validation_eval:
      every_steps: 100
      episodes: 10
    ablation: true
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
seeds: [0, 1, 2, 3, 4]
demos: 100
eval_split: test
eval_episodes: 50
comparisons:
  - a: difftop+bc
    b: bc
  - a: difftop+bc
    b: residual+bc
  - a: difftop+diffusion
    b: diffusion
  - a: difftop+diffusion
    b: residual+diffusion
stop_after_success_steps: 0
videos: 2
checkpoint: last
validation_eval:
  every_steps: 1000
  episodes: 10
validation_mean_last: 3
same_control: true
success: success_once
set: []
