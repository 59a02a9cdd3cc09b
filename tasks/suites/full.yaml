# The paper-scale table: every task x every policy x state, rgb and point-cloud observations, 3
# training seeds, 100 evaluation episodes per cell, each policy's own training length (its config in
# baselines/configs/). Meant for bigger machines: run it with as many workers as cores
# (`difftop bench --suite full --workers 64`); the estimated cost is in tasks/suites/README.md.
name: full
description: >-
  Every task x every policy x {state, rgb, pointcloud}, 3 training seeds, 100 evaluation episodes per
  cell, default training lengths.
tasks:
  - {task: lift_cube}
  - {task: stack_cube}
  - {task: peg_insertion}
  - {task: open_drawer}
  - {task: push_t}
observations: [state, rgb, pointcloud]
seeds: [0, 1, 2]
demos: 100
eval_episodes: 100
videos: 3
# Same control (docs/protocol.md rule 5): every chunked headline entry predicts 8 actions and executes 4
# per replan: DiffTOP's default (policy/configs/difftop.yaml); BC, Diffusion Policy and IBC+Diffusion are
# set to it per entry below (their defaults are 16 / 8), and a Residual takes its base's. The planner
# refuses a chunked non-ablation entry that differs. BC-RNN, IBC and DiffTOP+BC-RNN act one step at a
# time. (DiffTOP with a 16-action chunk diverged at its default learning rate.)
same_control: true
policies:
  - {name: bc, set: [policy.horizon=8, policy.n_action_steps=4]}
  - {name: bc_rnn}
  - {name: diffusion, set: [policy.horizon=8, policy.n_action_steps=4]}
  - {name: ibc}
  - {name: ibc+diffusion, policy: ibc, config: baselines/configs/ibc_diffusion.yaml, base: diffusion,
     set: [policy.horizon=8, policy.n_action_steps=4]}
  - {name: residual+bc, policy: residual, base: bc}
  - {name: residual+bc_rnn, policy: residual, base: bc_rnn}
  - {name: difftop+bc, policy: difftop, base: bc}
  - {name: residual+diffusion, policy: residual, base: diffusion}
  - {name: difftop+bc_rnn, policy: difftop, config: policy/configs/difftop_bc_rnn.yaml, base: bc_rnn}
  - {name: difftop+diffusion, policy: difftop, base: diffusion}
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
