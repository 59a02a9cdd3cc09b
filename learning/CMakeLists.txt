# The policy framework: Policy / ChunkedPolicy, the trainable-model interface and the training loop,
# policy metadata and checkpoints, frozen base policies, the shared LearnedPolicy body and THE policy
# registry type (its one list of policies is built in apps/policies.cc and passed where it is needed).
add_library(difftop_learning
  base_policy.cc
  learned_policy.cc
  parameter_groups.cc
  policy.cc
  policy_checkpoint.cc
  registry.cc
  trainer.cc
)
add_library(difftop::learning ALIAS difftop_learning)
target_link_libraries(difftop_learning PUBLIC difftop::core difftop::perception)
