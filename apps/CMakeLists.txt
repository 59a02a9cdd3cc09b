add_library(difftop_apps
  arg_checks.cc
  bench_command.cc
  cell_job.cc
  cli.cc
  commands.cc
  config_command.cc
  curves.cc
  data_checks.cc
  demos_command.cc
  eval_command.cc
  evaluate.cc
  policies.cc
  process_pool.cc
  reference_policies.cc
  render_command.cc
  rl_cell.cc
  rl_command.cc
  rl_report.cc
  report.cc
  runner.cc
  slurm_launcher.cc
  suite.cc
  train_command.cc
)
add_library(difftop::apps ALIAS difftop_apps)
target_link_libraries(difftop_apps PUBLIC difftop::tasks difftop::policy difftop::baselines difftop::rl)

add_executable(difftop main.cc)
target_link_libraries(difftop PRIVATE difftop::apps)
set_target_properties(difftop PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
