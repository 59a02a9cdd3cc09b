# The resolved suite (difftop bench)
name: claims
description: "The paper's comparisons and DiffTOP's ablations on lift_cube and open_drawer (state): every baseline's level, IBC+Diffusion against Diffusion and IBC at the same chunk and budget, the anchor and flat-cost ablations, and the zero / Gaussian initialization at the same total steps without anchor; 5 training seeds, 50 test episodes per cell."
tasks:
  - task: lift_cube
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
observations: [state]
policies:
  - name: bc
    policy: bc
    config: /work/wt-claims/baselines/configs/bc.yaml
    base: ""
    steps: 19000
    observations: []
    tasks: []
    set: [policy.horizon=8, policy.n_action_steps=4]
    ablation: false
  - name: diffusion
    policy: diffusion
    config: /work/wt-claims/baselines/configs/diffusion.yaml
    base: ""
    steps: 25000
    observations: []
    tasks: []
    set: [policy.horizon=8, policy.n_action_steps=4, policy.train.optimizer.grad_clip_norm=1.0]
    ablation: false
  - name: bc_rnn
    policy: bc_rnn
    config: /work/wt-claims/baselines/configs/bc_rnn.yaml
    base: ""
    steps: 3000
    observations: []
    tasks: []
    set: []
    validation_eval:
      every_steps: 250
      episodes: 10
    ablation: false
  - name: ibc
    policy: ibc
    config: /work/wt-claims/tasks/suites/configs/ibc_dfo2048.yaml
    base: ""
    steps: 10000
    observations: []
    tasks: []
    set: []
    ablation: false
  - name: ibc_h8
    policy: ibc
    config: /work/wt-claims/tasks/suites/configs/ibc_dfo2048.yaml
    base: ""
    steps: 10000
    observations: []
    tasks: []
    set: [policy.horizon=8, policy.n_action_steps=4]
    ablation: false
  - name: ibc+diffusion
    policy: ibc
    config: /work/wt-claims/tasks/suites/configs/ibc_diffusion_dfo2048.yaml
    base: diffusion
    steps: 10000
    observations: []
    tasks: []
    set: [policy.horizon=8, policy.n_action_steps=4]
    ablation: false
  - name: residual+bc
    policy: residual
    config: /work/wt-claims/baselines/configs/residual.yaml
    base: bc
    steps: 3000
    observations: []
    tasks: []
    set: []
    validation_eval:
      every_steps: 250
      episodes: 10
    ablation: false
  - name: difftop+bc
    policy: difftop
    config: /work/wt-claims/policy/configs/difftop.yaml
    base: bc
    steps: 1000
    observations: []
    tasks: []
    set: []
    validation_eval:
      every_steps: 100
      episodes: 10
    ablation: false
  - name: difftop+bc_no_anchor
    policy: difftop
    config: /work/wt-claims/policy/configs/difftop.yaml
    base: bc
    steps: 1000
    observations: []
    tasks: []
    set: [policy.model.magnitude_weight=0]
    validation_eval:
      every_steps: 100
      episodes: 10
    ablation: true
  - name: difftop+bc_full_cost
    policy: difftop
    config: /work/wt-claims/policy/configs/difftop.yaml
    base: bc
    steps: 1000
    observations: []
    tasks: []
    set: [policy.model.cost_init_scale=1.0]
    validation_eval:
      every_steps: 100
      episodes: 10
    ablation: true
  - name: bc_4k
    policy: bc
    config: /work/wt-claims/baselines/configs/bc.yaml
    base: ""
    steps: 4000
    observations: []
    tasks: [lift_cube]
    set: [policy.horizon=8, policy.n_action_steps=4]
    ablation: true
  - name: difftop+bc_4k
    policy: difftop
    config: /work/wt-claims/policy/configs/difftop.yaml
    base: bc_4k
    steps: 1000
    observations: []
    tasks: [lift_cube]
    set: []
    validation_eval:
      every_steps: 250
      episodes: 10
    ablation: true
  - name: difftop_zero_init
    policy: difftop
    config: /work/wt-claims/policy/configs/difftop_zero_init.yaml
    base: ""
    steps: 5000
    observations: []
    tasks: [lift_cube]
    set: [policy.model.magnitude_weight=0]
    validation_eval:
      every_steps: 250
      episodes: 10
    ablation: true
  - name: difftop_gaussian_init
    policy: difftop
    config: /work/wt-claims/policy/configs/difftop_gaussian_init.yaml
    base: ""
    steps: 5000
    observations: []
    tasks: [lift_cube]
    set: [policy.model.magnitude_weight=0]
    validation_eval:
      every_steps: 250
      episodes: 10
    ablation: true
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
  - a: difftop+bc
    b: bc
  - a: difftop+bc
    b: residual+bc
  - a: ibc+diffusion
    b: diffusion
  - a: ibc+diffusion
    b: ibc_h8
  - a: difftop+bc_no_anchor
    b: difftop+bc
  - a: difftop+bc_full_cost
    b: difftop+bc
  - a: difftop_zero_init
    b: difftop+bc_4k
  - a: difftop_gaussian_init
    b: difftop+bc_4k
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
