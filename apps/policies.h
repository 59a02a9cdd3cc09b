#pragma once
/// The project's policy registry: every policy, one line each (apps/policies.cc), in a fixed order.
/// The commands, the benchmark runner and evaluation take it from here and pass it on; the registry
/// type, and the generic load and train behind each line, live in learning/registry.h.
///
///   const PolicyRegistry& registry = Policies();
///   TrainedPolicy t = registry.Train("bc", request);
///   std::unique_ptr<LearnedPolicy> p = registry.Load("runs/bc");

#include "learning/registry.h"

namespace difftop {

/// Built on first use; never changes afterwards (safe to share between threads).
const PolicyRegistry& Policies();

}  // namespace difftop
