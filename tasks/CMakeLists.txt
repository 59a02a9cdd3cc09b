add_library(difftop_tasks
  common.cc
  demos.cc
  lift_cube.cc
  open_drawer.cc
  peg_insertion.cc
  registry.cc
  stack_cube.cc
)
add_library(difftop::tasks ALIAS difftop_tasks)
target_link_libraries(difftop_tasks PUBLIC difftop::envs PRIVATE Boost::headers)
