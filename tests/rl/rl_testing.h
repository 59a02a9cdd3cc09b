#pragma once
// Test helpers of the rl/ module: a toy environment without Bullet (a point moved towards a random target),
// toy episodes, a scratch directory and double copies of float batches for finite-difference tests.
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "core/json_io.h"
#include "rl/online_loop.h"
#include "rl/replay_buffer.h"
#include "rl/rl_config.h"
#include "rl/tdmpc_agent.h"

namespace difftop::testing {

/// A point in the plane, moved by 0.1 * action per step, towards a target drawn from the episode seed.
/// proprio (3): position (2), steps so far / horizon; state (4): target (2), target - position (2).
/// Reward 1 - tanh(5 |target - position|); success when the distance is below 0.05; `horizon` steps.
class PointEnv final : public RlEnv {
 public:
  explicit PointEnv(int horizon = 10) : horizon_(horizon) {}
  Observation Reset(uint64_t seed) override;
  RlStep Step(const Eigen::VectorXf& action) override;
  int action_dim() const override { return 2; }
  ObsDims dims() const override;

 private:
  Observation Observe() const;
  int horizon_;
  int t_ = 0;
  Eigen::Vector2f position_, target_;
};

/// An episode of `length` transitions whose observation k has proprio = (tag, k, 0) and state
/// (tag + k, 0, 0, 0), action k = (k / 100, -k / 100), reward k = tag * 1000 + k (for PointEnv's dims).
RlEpisode TaggedEpisode(int tag, int length);

/// A fresh directory under the system's temporary directory, removed by the destructor.
class ScratchDir {
 public:
  ScratchDir();
  ~ScratchDir();
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  std::string path() const { return dir_.string(); }

 private:
  std::filesystem::path dir_;
};

/// The batch in double precision.
SequenceBatchT<double> ToDouble(const SequenceBatch& batch);

/// A configuration small enough for loop tests: latent 8, 16-wide networks, horizon 3, a 2-iteration
/// 24-sample planner, batch 8, 20 seed steps, evaluation (2 episodes) and checkpoints every 20 steps.
RlConfig TinyLoopConfig();

/// One run of the online loop on PointEnv: the agent after it, the loop's summary and its log.
struct LoopRun {
  std::unique_ptr<RlAgent> agent;
  LoopSummary summary;
  std::vector<Json> log;
  /// The agent's model (both agent kinds are TdmpcAgents).
  const TdmpcModel<float>& model() const;
};

/// Runs agent `kind` (MakeRlAgent) for `steps` environment steps into `dir`: train seeds 1000 + i,
/// evaluation seeds j.
LoopRun RunLoop(const std::string& kind, const RlConfig& config, const std::string& dir, int64_t steps,
                uint64_t seed, bool resume = false);

/// The log's lines without the times (the only fields that may differ between identical runs).
std::vector<std::string> WithoutWallTime(std::vector<Json> log);

}  // namespace difftop::testing
