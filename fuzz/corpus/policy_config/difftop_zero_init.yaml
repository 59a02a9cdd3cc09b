difftop
# DiffTOP started from the zero chunk instead of a base policy: the paper's initialization ablation.
# Every other key takes the typed struct's defaults, which are those of policy/configs/difftop.yaml (a
# test checks it). No --base is needed.
init: zero
model: {magnitude_reference: zero}  # regularize towards 0, not towards the initial chunk
