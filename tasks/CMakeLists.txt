add_library(difftop_tasks
  articulation.cc
  cartpole_swingup.cc
  common.cc
  control_rewards.cc
  demos.cc
  lift_cube.cc
  open_drawer.cc
  peg_insertion.cc
  push_t.cc
  push_t_expert.cc
  push_t_geometry.cc
  reacher_easy.cc
  reach.cc
  registry.cc
  stack_cube.cc
)
add_library(difftop::tasks ALIAS difftop_tasks)
target_link_libraries(difftop_tasks PUBLIC difftop::envs PRIVATE Boost::headers)
# Boost.Geometry (push_t_geometry: the footprint's union, exact overlaps, distances): Boost 1.74 rescales
# coordinates to integers in overlay operations by default, which costs ~1e-7 relative accuracy; use plain
# floating point.
target_compile_definitions(difftop_tasks PRIVATE BOOST_GEOMETRY_NO_ROBUSTNESS)
