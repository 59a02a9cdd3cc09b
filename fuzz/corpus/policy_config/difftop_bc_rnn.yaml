difftop
# DiffTOP on a BC-RNN base (the paper's DiffTOP+BC-RNN row): policy/configs/difftop.yaml (the typed
# struct's defaults) with a horizon of one. BC-RNN is recurrent and predicts one action per step (baselines/bc_rnn.h), so DiffTOP optimizes
# that single action (its cost is f(z_0, a_0) plus the terminal cost of z_1 = d(z_0, a_0)) and re-plans
# every step, querying the base exactly once per step as a recurrent base needs. Train with
# `difftop train --policy difftop --config policy/configs/difftop_bc_rnn.yaml --base <bc_rnn checkpoint>`.
model: {horizon: 1}      # H: BC-RNN's one action per step
n_action_steps: 1        # re-plan every step
