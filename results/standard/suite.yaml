# The resolved suite (difftop bench)
name: standard
description: Every task, the main policies (BC, Diffusion Policy, Residual-on-BC, DiffTOP-on-BC), 3 training seeds, 50 evaluation episodes per cell; state observations except peg insertion (point clouds).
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
    observations: [pointcloud]
    demos: 100
    eval_episodes: 50
    eval_seed_start: 100000
    steps:
      bc: 600
      difftop+bc: 200
      diffusion: 600
      residual+bc: 300
  - task: push_t
    observations: [state]
    demos: 100
    eval_episodes: 50
    eval_seed_start: 100000
    steps:
      {}
observations: [state]
policies:
  - name: bc
    policy: bc
    config: /work/main/baselines/configs/bc.yaml
    base: ""
    steps: 3000
    observations: []
  - name: diffusion
    policy: diffusion
    config: /work/main/baselines/configs/diffusion.yaml
    base: ""
    steps: 3000
    observations: []
  - name: residual+bc
    policy: residual
    config: /work/main/baselines/configs/residual.yaml
    base: bc
    steps: 1000
    observations: []
  - name: difftop+bc
    policy: difftop
    config: /work/main/policy/configs/difftop.yaml
    base: bc
    steps: 1000
    observations: []
seeds: [0, 1, 2]
demos: 100
eval_episodes: 50
stop_after_success_steps: 0
videos: 2
checkpoint: last
success: success_once
