add_library(difftop_tasks
  tasks.cc
)
add_library(difftop::tasks ALIAS difftop_tasks)
target_link_libraries(difftop_tasks PUBLIC difftop::envs PRIVATE Boost::headers)
