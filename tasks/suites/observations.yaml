# The observation-mode table (README): BC under state, rgb and pointcloud observations on lift_cube and
# push_t, and under rgb and pointcloud DiffTOP on the BC base against DiffTOP from the zero and the
# Gaussian initial chunk (the paper's initialization ablation). Sized for about an hour on 2 cores
# (`difftop bench --suite observations --workers 2`): one training seed, short training (image and
# point-cloud encoders cost 0.3 - 0.5 s per batch-64 step here), 20 evaluation episodes per cell.
name: observations
description: >-
  BC per observation mode, and DiffTOP+BC against DiffTOP from the zero / Gaussian chunk under rgb and
  point clouds, on lift_cube and push_t (1 training seed, short training, 20 evaluation episodes).
tasks:
  - {task: lift_cube}
  - {task: push_t}
observations: [state, rgb, pointcloud]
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
  - {name: bc, steps: 600, set: [policy.horizon=8, policy.n_action_steps=4]}
  - {name: difftop+bc, policy: difftop, base: bc, steps: 200, observations: [rgb, pointcloud]}
  - {name: difftop_zero_init, policy: difftop, config: policy/configs/difftop_zero_init.yaml, steps: 200,
     observations: [rgb, pointcloud]}
  - {name: difftop_gaussian_init, policy: difftop, config: policy/configs/difftop_gaussian_init.yaml,
     steps: 200, observations: [rgb, pointcloud]}
  # Reference rows (docs/protocol.md): the zero action and the scripted expert, untrained, on the test seeds.
  - {name: noop}
  - {name: expert}
# Paired differences of the report (a - b per training seed, on the same test seeds; apps/report.h).
comparisons:
  - {a: difftop+bc, b: bc}
  - {a: difftop_zero_init, b: difftop+bc}
  - {a: difftop_gaussian_init, b: difftop+bc}
