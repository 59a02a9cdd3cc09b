ibc
# IBC+Diffusion (the paper's Table 1): IBC whose test-time optimization starts around a frozen Diffusion
# Policy's chunk instead of uniformly in the action box (baselines/ibc.h, seed_from_base). Train with
#   difftop train --policy ibc --config baselines/configs/ibc_diffusion.yaml --base <diffusion checkpoint dir> ...
# The base is copied into <out>/base/, so eval needs only the IBC checkpoint. n_obs and horizon match the
# diffusion defaults (baselines/configs/diffusion.yaml: n_obs 2, horizon 16, n_action_steps 8); the base's
# horizon must be at least this one. Keys not given take the defaults of baselines/configs/ibc.yaml.
n_obs: 2
horizon: 16
n_action_steps: 8
seed_from_base: true
base_noise_scale: 0.1
inference: dfo
dfo: {samples: 16384, iterations: 3, noise_scale: 0.1, noise_shrink: 0.5}
