# The resolved suite (difftop bench)
name: baselines
description: Every policy and combination of the paper's Table 1 on lift_cube and push_t, state observations (1 training seed, short training, 20 evaluation episodes; IBC with 2048 DFO samples).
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
  - name: bc_rnn
    policy: bc_rnn
    config: /work/main/baselines/configs/bc_rnn.yaml
    base: ""
    steps: 1000
    observations: []
  - name: diffusion
    policy: diffusion
    config: /work/main/baselines/configs/diffusion.yaml
    base: ""
    steps: 8000
    observations: []
  - name: ibc
    policy: ibc
    config: /work/main/tasks/suites/configs/ibc_dfo2048.yaml
    base: ""
    steps: 1000
    observations: []
  - name: residual+bc
    policy: residual
    config: /work/main/baselines/configs/residual.yaml
    base: bc
    steps: 500
    observations: []
  - name: residual+bc_rnn
    policy: residual
    config: /work/main/baselines/configs/residual.yaml
    base: bc_rnn
    steps: 500
    observations: []
  - name: residual+diffusion
    policy: residual
    config: /work/main/baselines/configs/residual.yaml
    base: diffusion
    steps: 500
    observations: []
  - name: ibc+diffusion
    policy: ibc
    config: /work/main/tasks/suites/configs/ibc_diffusion_dfo2048.yaml
    base: diffusion
    steps: 500
    observations: []
  - name: difftop+bc
    policy: difftop
    config: /work/main/policy/configs/difftop.yaml
    base: bc
    steps: 300
    observations: []
  - name: difftop+bc_rnn
    policy: difftop
    config: /work/main/policy/configs/difftop_bc_rnn.yaml
    base: bc_rnn
    steps: 300
    observations: []
  - name: difftop+diffusion
    policy: difftop
    config: /work/main/policy/configs/difftop.yaml
    base: diffusion
    steps: 300
    observations: []
seeds: [0]
demos: 100
eval_episodes: 20
stop_after_success_steps: 0
videos: 1
checkpoint: last
success: success_once
