add_library(difftop_baselines
  denoisers.cc
  diffusion.cc
  diffusion_schedule.cc
  ibc.cc
  bc.cc
  bc_rnn.cc
  gmm.cc
  residual.cc
)
add_library(difftop::baselines ALIAS difftop_baselines)
target_link_libraries(difftop_baselines PUBLIC difftop::learning)
