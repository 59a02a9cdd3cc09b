add_library(difftop_policy
  difftop_policy.cc
  trajectory_optimizer.cc
  trajectory_problem.cc
)
add_library(difftop::policy ALIAS difftop_policy)
target_link_libraries(difftop_policy PUBLIC difftop::learning PRIVATE Ceres::ceres)
