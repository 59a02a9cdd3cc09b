target_sources(difftop_core PRIVATE
  conv2d.cc
  gru.cc
  init.cc
  layers.cc
  max_pool_groups.cc
  normalizer.cc
  optim.cc
  sequential.cc
)
