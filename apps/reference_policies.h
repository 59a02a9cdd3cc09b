#pragma once
/// Reference rows of the tables (docs/protocol.md): policies that need no demonstrations and no
/// training, evaluated on the same seeds as every trained policy, so that a table shows what doing
/// nothing and what the task's scripted expert score.
///
///   noop    the zero action at every step (the starting state, e.g. push_t's starting overlap); with
///           absolute position actions the TCP's own position (RobotConfig::HoldAction)
///   expert  the task's scripted expert (Task::MakeExpert, the one `difftop demos` records), seeded as
///           in recording: Rng(EpisodeSeed(task, "expert", seed))
///
///   std::unique_ptr<Policy> p = MakeReferencePolicy("expert", task, "state");
///   std::vector<EpisodeRecord> records = Evaluate(p.get(), task, seeds);
///
/// The expert reads privileged simulator state, which a Policy does not see: it keeps its own replica of
/// the environment, reset with the episode's seed and stepped with the actions it returns. The simulator
/// is deterministic (envs/env.h: same seed and actions, bit-identical states), so the replica is in the
/// evaluated environment's state at every step, and the expert acts as in `difftop demos` (tested: the
/// same successes and step counts as RunExpertEpisode). This costs a second physics simulation per
/// episode. The evaluator stays unaware of the kind (learning/policy.h). Reference policies have no
/// checkpoint: Save throws std::logic_error.

#include <memory>
#include <string>
#include <vector>

#include "envs/task_config.h"
#include "learning/policy.h"

namespace difftop {

/// "noop", "expert".
const std::vector<std::string>& ReferenceKinds();
bool IsReferenceKind(const std::string& kind);

/// The reference policy `kind` for `task`, reporting observation mode `obs` (it ignores the observations).
/// std::invalid_argument for a kind that is not a reference kind.
std::unique_ptr<Policy> MakeReferencePolicy(const std::string& kind, const TaskConfig& task, const std::string& obs);

}  // namespace difftop
