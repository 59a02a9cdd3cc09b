# Every policy of the paper's Table 1 on lift_cube and push_t with state observations (README): the
# baselines, the combinations on a frozen base (residual+X, difftop+X, ibc+diffusion), and DiffTOP.
# Sized for about 40 minutes on 2 cores (`difftop bench --suite baselines --workers 2`): one training
# seed, short training, 20 evaluation episodes per cell; IBC acts with 2048 DFO samples (its default
# 16384 cost 178 ms per action).
name: baselines
description: >-
  Every policy and combination of the paper's Table 1 on lift_cube and push_t, state observations
  (1 training seed, short training, 20 evaluation episodes; IBC with 2048 DFO samples).
tasks:
  - {task: lift_cube}
  - {task: push_t}
observations: [state]
seeds: [0]
demos: 100
eval_episodes: 20
videos: 1
# Same control (docs/protocol.md rule 5): every chunked headline entry predicts 8 actions and executes 4
# per replan: DiffTOP's default (policy/configs/difftop.yaml); BC, Diffusion Policy and IBC+Diffusion are
# set to it per entry below (their defaults are 16 / 8), and a Residual takes its base's. The planner
# refuses a chunked non-ablation entry that differs. (DiffTOP with a 16-action chunk diverged at its
# default learning rate.)
same_control: true
policies:
  - {name: bc, steps: 2000, set: [policy.horizon=8, policy.n_action_steps=4]}
  - {name: bc_rnn, steps: 1000}
  - {name: diffusion, steps: 8000, set: [policy.horizon=8, policy.n_action_steps=4]}
  - {name: ibc, config: tasks/suites/configs/ibc_dfo2048.yaml, steps: 1000}
  - {name: residual+bc, policy: residual, base: bc, steps: 500}
  - {name: residual+bc_rnn, policy: residual, base: bc_rnn, steps: 500}
  - {name: residual+diffusion, policy: residual, base: diffusion, steps: 500}
  - {name: ibc+diffusion, policy: ibc, config: tasks/suites/configs/ibc_diffusion_dfo2048.yaml, base: diffusion,
     steps: 500, set: [policy.horizon=8, policy.n_action_steps=4]}
  - {name: difftop+bc, policy: difftop, base: bc, steps: 300}
  - {name: difftop+bc_rnn, policy: difftop, config: policy/configs/difftop_bc_rnn.yaml, base: bc_rnn, steps: 300}
  - {name: difftop+diffusion, policy: difftop, base: diffusion, steps: 300}
  # Reference rows (docs/protocol.md): the zero action and the scripted expert, untrained, on the test seeds.
  - {name: noop}
  - {name: expert}
# Paired differences of the report (a - b per training seed, on the same test seeds; apps/report.h).
comparisons:
  - {a: difftop+bc, b: bc}
  - {a: difftop+bc, b: residual+bc}
  - {a: difftop+diffusion, b: diffusion}
  - {a: difftop+diffusion, b: residual+diffusion}
  - {a: ibc+diffusion, b: diffusion}
  - {a: ibc+diffusion, b: ibc}
