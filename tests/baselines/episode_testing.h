#pragma once
// The observations of a toy demonstration episode (tests/baselines/baselines_testing.h) as an environment
// would give them, for acting policies in tests.

#include <string>
#include <vector>

#include "core/observation.h"

namespace difftop::testing {

/// Observations o_0 .. o_{T-1} of episode e of the demonstration file at `path` (agent_pos -> proprio,
/// object -> state, rgb_front -> the camera "front", points -> points; whichever the file holds).
std::vector<Observation> EpisodeObservations(const std::string& path, int e);

}  // namespace difftop::testing
