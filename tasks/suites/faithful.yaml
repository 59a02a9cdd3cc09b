# DiffTOP's two forms side by side (README): the default vector-residual form (policy/configs/difftop.yaml)
# and the released code's form (policy/configs/difftop_faithful.yaml: one scalar residual 1000 - G over
# the chunk, 100 LM steps of 3e-5, truncated backward), both on the same BC base, on lift_cube and push_t
# with state observations. Sized for about 15 minutes on 2 cores (`difftop bench --suite faithful
# --workers 2`): 1 training seed, 300 DiffTOP steps, 20 evaluation episodes.
name: faithful
description: >-
  DiffTOP's default (vector residuals) and released-code (scalar chunk) forms on the same BC base,
  lift_cube and push_t, state observations (1 seed, 300 DiffTOP steps, 20 evaluation episodes).
tasks:
  - {task: lift_cube}
  - {task: push_t}
observations: [state]
seeds: [0]
demos: 100
eval_episodes: 20
videos: 1
# Same control (docs/protocol.md rule 5): every chunked headline entry predicts 8 actions and executes 4
# per replan: DiffTOP's default (policy/configs/difftop.yaml); BC, Diffusion Policy are set to it per
# entry below (their defaults are 16 / 8), and a Residual takes its base's. The planner refuses a chunked
# non-ablation entry that differs. (DiffTOP with a 16-action chunk diverged at its default learning rate.)
same_control: true
policies:
  - {name: bc, steps: 2000, set: [policy.horizon=8, policy.n_action_steps=4]}
  - {name: difftop+bc, policy: difftop, base: bc, steps: 300}
  # The released code's form keeps its own control (horizon 4, 4 executed): a comparison of forms, marked
  # as an ablation so that same_control holds the headline entries only.
  - {name: difftop_faithful+bc, policy: difftop, config: policy/configs/difftop_faithful.yaml, base: bc, steps: 300,
     ablation: true}
  # Reference rows (docs/protocol.md): the zero action and the scripted expert, untrained, on the test seeds.
  - {name: noop}
  - {name: expert}
# Paired differences of the report (a - b per training seed, on the same test seeds; apps/report.h).
comparisons:
  - {a: difftop+bc, b: bc}
  - {a: difftop_faithful+bc, b: difftop+bc}
