# The resolved suite (difftop bench)
name: tune_diffusion_lr
description: Diffusion Policy learning rate 1e-4 / 3e-4 / 1e-3 / 3e-3 / 1e-2 on lift_cube and stack_cube (state), 12000 steps, 2 seeds, validation seeds only.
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
observations: [state]
policies:
  - name: diffusion_lr1e-4
    policy: diffusion
    config: /work/main/baselines/configs/diffusion.yaml
    base: ""
    steps: 12000
    observations: []
    set: [policy.horizon=8, policy.n_action_steps=4, policy.train.optimizer.lr=1.0e-4]
    ablation: false
  - name: diffusion_lr3e-4
    policy: diffusion
    config: /work/main/baselines/configs/diffusion.yaml
    base: ""
    steps: 12000
    observations: []
    set: [policy.horizon=8, policy.n_action_steps=4, policy.train.optimizer.lr=3.0e-4]
    ablation: false
  - name: diffusion_lr1e-3
    policy: diffusion
    config: /work/main/baselines/configs/diffusion.yaml
    base: ""
    steps: 12000
    observations: []
    set: [policy.horizon=8, policy.n_action_steps=4, policy.train.optimizer.lr=1.0e-3]
    ablation: false
  - name: diffusion_lr3e-3
    policy: diffusion
    config: /work/main/baselines/configs/diffusion.yaml
    base: ""
    steps: 12000
    observations: []
    set: [policy.horizon=8, policy.n_action_steps=4, policy.train.optimizer.lr=3.0e-3]
    ablation: false
  - name: diffusion_lr1e-2
    policy: diffusion
    config: /work/main/baselines/configs/diffusion.yaml
    base: ""
    steps: 12000
    observations: []
    set: [policy.horizon=8, policy.n_action_steps=4, policy.train.optimizer.lr=1.0e-2]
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
seeds: [0, 1]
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
