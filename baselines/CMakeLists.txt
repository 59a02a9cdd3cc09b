add_library(difftop_baselines
  base_policy.cc
  bc.cc
  bc_rnn.cc
  gmm.cc
  policy_checkpoint.cc
  residual.cc
  trainer.cc
)
add_library(difftop::baselines ALIAS difftop_baselines)
target_link_libraries(difftop_baselines PUBLIC difftop::core difftop::perception)
