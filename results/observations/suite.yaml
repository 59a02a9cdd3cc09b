# The resolved suite (difftop bench)
name: observations
description: BC per observation mode, and DiffTOP+BC against DiffTOP from the zero / Gaussian chunk under rgb and point clouds, on lift_cube and push_t (1 training seed, short training, 20 evaluation episodes).
tasks:
  - task: lift_cube
    observations: [state, rgb, pointcloud]
    demos: 100
    eval_episodes: 20
    eval_seed_start: 100000
    steps:
      {}
  - task: push_t
    observations: [state, rgb, pointcloud]
    demos: 100
    eval_episodes: 20
    eval_seed_start: 100000
    steps:
      {}
observations: [state, rgb, pointcloud]
policies:
  - name: bc
    policy: bc
    config: /work/main/baselines/configs/bc.yaml
    base: ""
    steps: 600
    observations: []
  - name: difftop+bc
    policy: difftop
    config: /work/main/policy/configs/difftop.yaml
    base: bc
    steps: 200
    observations: [rgb, pointcloud]
  - name: difftop_zero_init
    policy: difftop
    config: /work/main/policy/configs/difftop_zero_init.yaml
    base: ""
    steps: 200
    observations: [rgb, pointcloud]
  - name: difftop_gaussian_init
    policy: difftop
    config: /work/main/policy/configs/difftop_gaussian_init.yaml
    base: ""
    steps: 200
    observations: [rgb, pointcloud]
seeds: [0]
demos: 100
eval_episodes: 20
stop_after_success_steps: 0
videos: 1
checkpoint: last
success: success_once
