add_library(difftop_baselines
  baselines.cc
)
add_library(difftop::baselines ALIAS difftop_baselines)
target_link_libraries(difftop_baselines PUBLIC difftop::core difftop::perception)
