# The paper's claims and DiffTOP's own ablations under the protocol (docs/protocol.md), on the two state
# tasks every policy should learn, beside the standard suite (which is at its ~10-hour budget):
#
# - the levels of BC-RNN and IBC, which the standard suite does not train (lift_cube >= 0.95, open_drawer
#   >= 0.90 for every baseline), beside BC, Diffusion Policy, Residual+BC and DiffTOP+BC trained exactly
#   as in tasks/suites/standard.yaml (the same entries, so the same cells);
# - IBC+Diffusion against Diffusion Policy and against IBC with the same chunk (8 predicted, 4 executed),
#   the same step budget and the same counter-examples (256 uniform in the action box);
# - DiffTOP's anchor term (magnitude_weight) and flat initial cost (cost_init_scale 0.01) ablated
#   separately on DiffTOP+BC;
# - the initialization ablation with the same total training steps and no anchor: DiffTOP from the zero
#   chunk and from Gaussian noise trained 5000 steps against DiffTOP+BC's 4000 BC + 1000 DiffTOP steps
#   (BC's validation plateau on lift_cube is at 4000 steps, results/budgets/budgets.md), lift_cube only.
#
# Budgets: BC, Diffusion Policy, Residual and DiffTOP as in the standard suite (results/budgets); BC-RNN
# 3000, its plateau on lift_cube (the only task its budget curve finished on); IBC 10000 steps, the length
# the budgets suite gives it (its curves there did not finish, so no plateau chose it): the validation
# curves of this run (curves/) show whether either was still rising. Estimated 5-6 hours on 2 cores (at
# the per-step costs of results/budgets/timing.md; IBC from results/baselines)
# (`difftop bench --suite claims --workers 2 --resume`; tasks/suites/README.md).
name: claims
description: >-
  The paper's comparisons and DiffTOP's ablations on lift_cube and open_drawer (state): every baseline's
  level, IBC+Diffusion against Diffusion and IBC at the same chunk and budget, the anchor and flat-cost
  ablations, and the zero / Gaussian initialization at the same total steps without anchor; 5 training
  seeds, 50 test episodes per cell.
tasks:
  - {task: lift_cube}
  - {task: open_drawer}
observations: [state]
seeds: [0, 1, 2, 3, 4]
demos: 100
eval_episodes: 50
videos: 1
validation_eval: {every_steps: 1000, episodes: 10}
validation_mean_last: 3
# Same control (rule 5): every chunked headline entry predicts 8 actions and executes 4 per replan. BC-RNN
# and IBC at its default (one action per step) are not chunked.
same_control: true
policies:
  - {name: bc, steps: 19000, set: [policy.horizon=8, policy.n_action_steps=4]}
  - {name: diffusion, steps: 25000,
     set: [policy.horizon=8, policy.n_action_steps=4, policy.train.optimizer.grad_clip_norm=1.0]}
  - {name: bc_rnn, steps: 3000, validation_eval: {every_steps: 250, episodes: 10}}
  # IBC as shipped (one action per step, 2048 DFO samples as in the baselines suite).
  - {name: ibc, config: tasks/suites/configs/ibc_dfo2048.yaml, steps: 10000}
  # IBC with the chunk of IBC+Diffusion and Diffusion Policy: the fair reference for IBC+Diffusion.
  - {name: ibc_h8, policy: ibc, config: tasks/suites/configs/ibc_dfo2048.yaml, steps: 10000,
     set: [policy.horizon=8, policy.n_action_steps=4]}
  # IBC+Diffusion: the same energy model, budget and counter-examples; DFO starts around the frozen
  # 25000-step Diffusion Policy's chunk.
  - {name: ibc+diffusion, policy: ibc, config: tasks/suites/configs/ibc_diffusion_dfo2048.yaml, base: diffusion,
     steps: 10000, set: [policy.horizon=8, policy.n_action_steps=4]}
  - {name: residual+bc, policy: residual, base: bc, steps: 3000, validation_eval: {every_steps: 250, episodes: 10}}
  - {name: difftop+bc, policy: difftop, base: bc, steps: 1000, validation_eval: {every_steps: 100, episodes: 10}}
  # DiffTOP's additions, one at a time: no anchor toward the base's chunk, and a learned cost initialised
  # at full scale instead of nearly flat.
  - {name: difftop+bc_no_anchor, policy: difftop, base: bc, steps: 1000, set: [policy.model.magnitude_weight=0],
     ablation: true, validation_eval: {every_steps: 100, episodes: 10}}
  - {name: difftop+bc_full_cost, policy: difftop, base: bc, steps: 1000, set: [policy.model.cost_init_scale=1.0],
     ablation: true, validation_eval: {every_steps: 100, episodes: 10}}
  # The initialization ablation at one total budget (5000 steps), lift_cube only (a 5000-step DiffTOP
  # cell costs ~5x a 1000-step one).
  - {name: bc_4k, policy: bc, steps: 4000, set: [policy.horizon=8, policy.n_action_steps=4], ablation: true,
     tasks: [lift_cube]}
  - {name: difftop+bc_4k, policy: difftop, base: bc_4k, steps: 1000, ablation: true, tasks: [lift_cube],
     validation_eval: {every_steps: 250, episodes: 10}}
  - {name: difftop_zero_init, policy: difftop, config: policy/configs/difftop_zero_init.yaml, steps: 5000,
     set: [policy.model.magnitude_weight=0], ablation: true, tasks: [lift_cube],
     validation_eval: {every_steps: 250, episodes: 10}}
  - {name: difftop_gaussian_init, policy: difftop, config: policy/configs/difftop_gaussian_init.yaml,
     steps: 5000, set: [policy.model.magnitude_weight=0], ablation: true, tasks: [lift_cube],
     validation_eval: {every_steps: 250, episodes: 10}}
  - {name: noop}
  - {name: expert}
comparisons:
  - {a: difftop+bc, b: bc}
  - {a: difftop+bc, b: residual+bc}
  - {a: ibc+diffusion, b: diffusion}
  - {a: ibc+diffusion, b: ibc_h8}
  - {a: difftop+bc_no_anchor, b: difftop+bc}
  - {a: difftop+bc_full_cost, b: difftop+bc}
  - {a: difftop_zero_init, b: difftop+bc_4k}
  - {a: difftop_gaussian_init, b: difftop+bc_4k}
