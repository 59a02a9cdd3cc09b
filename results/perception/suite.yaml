# The resolved suite (difftop bench)
name: perception
description: BC under rgb and point-cloud observations on lift_cube and open_drawer (5 training seeds, 5000 steps, 50 test episodes per cell), and on lift_cube BC at 2000 steps, the budget its validation curves chose.
tasks:
  - task: lift_cube
    observations: [rgb, pointcloud]
    demos: 100
    eval_episodes: 50
    eval_seed_start: 100000
    steps:
      {}
  - task: open_drawer
    observations: [rgb, pointcloud]
    demos: 100
    eval_episodes: 50
    eval_seed_start: 100000
    steps:
      {}
observations: [rgb, pointcloud]
policies:
  - name: bc
    policy: bc
    config: /work/main/baselines/configs/bc.yaml
    base: ""
    steps: 5000
    observations: []
    tasks: []
    set: [policy.horizon=8, policy.n_action_steps=4]
    ablation: false
  - name: bc_2k
    policy: bc
    config: /work/main/baselines/configs/bc.yaml
    base: ""
    steps: 2000
    observations: []
    tasks: [lift_cube]
    set: [policy.horizon=8, policy.n_action_steps=4]
    validation_eval:
      every_steps: 250
      episodes: 10
    ablation: false
  - name: noop
    policy: noop
    config: ""
    base: ""
    observations: []
    tasks: []
    set: []
    ablation: false
  - name: expert
    policy: expert
    config: ""
    base: ""
    observations: []
    tasks: []
    set: []
    ablation: false
seeds: [0, 1, 2, 3, 4]
demos: 100
eval_split: test
eval_episodes: 50
comparisons:
  - a: bc_2k
    b: bc
stop_after_success_steps: 0
videos: 1
checkpoint: last
validation_eval:
  every_steps: 1000
  episodes: 10
validation_mean_last: 3
same_control: true
success: success_once
set: []
