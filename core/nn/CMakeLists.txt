target_sources(difftop_core PRIVATE
  conv1d.cc
  conv2d.cc
  flops.cc
  group_norm.cc
  gru.cc
  init.cc
  layers.cc
  max_pool_groups.cc
  normalizer.cc
  optim.cc
  packed_matrix.cc
  sequential.cc
)
