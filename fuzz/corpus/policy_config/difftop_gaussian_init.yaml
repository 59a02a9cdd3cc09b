difftop
# DiffTOP started from N(0, init_std^2) noise, clipped to the box instead of a base policy: the paper's initialization ablation.
# Every other key takes the typed struct's defaults, which are those of policy/configs/difftop.yaml (a
# test checks it). No --base is needed.
init: gaussian
model: {magnitude_reference: zero}  # regularize towards 0, not towards the initial chunk
