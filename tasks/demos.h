#pragma once
/// Recording scripted-expert demonstrations into HDF5 (core/demo_file.h) and replaying them.

#include <string>
#include <vector>

#include "core/demo_file.h"
#include "envs/env.h"
#include "envs/task_config.h"

namespace difftop {

struct RecordOptions {
  int episodes = 100;                          // rollouts, on seeds demos.seed_start + 0..episodes-1
  std::vector<std::string> observations = {"state"};  // state | rgb | pointcloud
  bool keep_failed = false;                    // keep unsuccessful rollouts too
  int stop_after_success_steps = 5;            // end a rollout once success held this long
  bool progress = true;
  /// Stored as /data.attrs['cache_key'] when not empty (core/demo_file.h).
  std::string cache_key;
  /// Throw (writing nothing) when no rollout was kept, instead of writing a file of no demonstrations.
  bool require_kept = false;
};

struct RecordStats {
  int attempted = 0;
  int kept = 0;
  int dropped = 0;
  int succeeded = 0;
  double success_rate() const { return attempted ? static_cast<double>(succeeded) / attempted : 0.0; }
};

/// Appends observation `obs` to `episode` under the keys of the layout (agent_pos, object, rgb_<cam>,
/// depth_<cam>, points) for the requested modes.
void AppendObservation(const Observation& obs, const std::vector<std::string>& modes, DemoEpisode* episode);

/// Rolls out the task's expert on the training seeds and writes `path`, atomically: an existing file
/// there stays intact until the new one is complete, and is untouched when recording fails. Throws
/// ConfigError when the seeds would overlap the validation or
/// evaluation (test) seeds, std::runtime_error when
/// `require_kept` and the expert succeeded on none.
RecordStats RecordDemos(const TaskConfig& config, const RecordOptions& options, const std::string& path);

/// Runs one expert episode on `seed` (no file). Used by the contract tests and `demos`.
DemoEpisode RunExpertEpisode(Env* env, uint64_t seed, const std::vector<std::string>& modes);

struct ReplayReport {
  int steps = 0;
  bool states_match = false;  // bit-identical at every step
  double max_abs_state_diff = 0.0;
  int first_mismatch_step = -1;
  bool success = false;       // success of the replayed episode
};

/// Rebuilds the environment from the file's env_meta, replays demo k's actions from its seed and
/// compares the simulator states. If `video_path` is not empty, writes an MP4 of camera `camera` (the
/// first camera when empty).
ReplayReport ReplayDemo(const std::string& path, int k, const std::string& video_path = "",
                        const std::string& camera = "");

}  // namespace difftop
