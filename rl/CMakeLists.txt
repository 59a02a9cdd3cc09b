# Online reinforcement learning: the replay buffer, the planners (MPPI; DiffTOP-RL's Levenberg-Marquardt over
# policy/'s trajectory optimizer), TD-MPC, DiffTOP-RL and the online loop. It never sees Bullet: the loop steps
# an RlEnv (rl/online_loop.h), which apps/ adapts from envs/'s Env.
add_library(difftop_rl
  difftop_rl.cc
  mppi.cc
  online_loop.cc
  priority_tree.cc
  replay_buffer.cc
  return_residual.cc
  tdmpc_agent.cc
  tdmpc_model.cc
)
add_library(difftop::rl ALIAS difftop_rl)
target_link_libraries(difftop_rl PUBLIC difftop::core difftop::perception difftop::policy)
