# The default suite of `difftop bench`: two tasks with state observations, BC, BC-RNN, Residual-on-BC
# and DiffTOP-on-BC, one training seed, short training. Meant to finish in about 20 minutes on 2 cores (`difftop bench
# --workers 2`); see tasks/suites/README.md for the measured costs. A smoke test of the whole pipeline
# and a first look at the policies, not a result to quote.
name: quick
description: >-
  Smoke-scale comparison on lift_cube and push_t with state observations (1 training seed, short
  training, 20 evaluation episodes per cell).
tasks:
  - {task: lift_cube, demos: 50}
  - {task: push_t, demos: 50, steps: {bc: 2000}}
observations: [state]
seeds: [0]
eval_episodes: 20
videos: 2
# Evaluation during training (rule 2), kept cheap: the first 5 validation seeds every 250 steps (100 for
# DiffTOP) and at the last step; curves in curves/.
validation_eval: {every_steps: 250, episodes: 5}
# Same control (docs/protocol.md rule 5): every chunked headline entry predicts 8 actions and executes 4
# per replan: DiffTOP's default (policy/configs/difftop.yaml); BC, Diffusion Policy are set to it per
# entry below (their defaults are 16 / 8), and a Residual takes its base's. The planner refuses a chunked
# non-ablation entry that differs. (DiffTOP with a 16-action chunk diverged at its default learning rate.)
same_control: true
policies:
  - {name: bc, steps: 1000, set: [policy.horizon=8, policy.n_action_steps=4]}
  - {name: bc_rnn, steps: 1000}
  - {name: residual+bc, policy: residual, base: bc, steps: 500}
  - {name: difftop+bc, policy: difftop, base: bc, steps: 300, validation_eval: {every_steps: 100, episodes: 5}}
  # Reference rows (docs/protocol.md): the zero action and the scripted expert, untrained, on the test seeds.
  - {name: noop}
  - {name: expert}
# Paired differences of the report (a - b per training seed, on the same test seeds; apps/report.h).
comparisons:
  - {a: difftop+bc, b: bc}
  - {a: difftop+bc, b: residual+bc}
