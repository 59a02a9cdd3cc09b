#pragma once
/// The interface the online loop (rl/online_loop.h) drives: an agent that acts on observations, learns
/// from the replay buffer and saves / restores its whole state (networks, optimizers, targets, counters)
/// in a checkpoint. Randomness comes from the Rng of each call (the loop derives one per environment step
/// and per update from the run's seed), so an agent holds no random state to save.

#include <Eigen/Core>
#include <cstdint>
#include <string>

#include "core/checkpoint.h"
#include "core/observation.h"
#include "rl/replay_buffer.h"

namespace difftop {

/// What one update did (for the log).
struct RlUpdateInfo {
  double model_loss = 0.0;
  double consistency_loss = 0.0;
  double reward_loss = 0.0;
  double value_loss = 0.0;
  double pi_loss = 0.0;
  double grad_norm = 0.0;
  /// DiffTOP-RL's policy-gradient loss (has_pg: computed in this update) and its solves or backward
  /// passes that gave no gradient.
  bool has_pg = false;
  double pg_loss = 0.0;
  int pg_solver_failures = 0;
};

class RlAgent {
 public:
  virtual ~RlAgent() = default;
  /// "tdmpc" or "difftop_rl"
  virtual std::string kind() const = 0;
  /// The action (in [-1, 1]^A) for `obs` at environment step `env_step` (schedules follow it);
  /// `first_step`: the episode's first action; `eval`: no exploration.
  virtual Eigen::VectorXf Act(const Observation& obs, int64_t env_step, bool first_step, bool eval,
                              Rng* rng) = 0;
  /// How the agent samples its replay buffer (sequence horizon, prioritized replay): the loop builds its
  /// buffer with it.
  virtual ReplaySampling replay_sampling() const = 0;
  /// One gradient update from `buffer` (built with replay_sampling()) at environment step `env_step`; a
  /// prioritized buffer gets the sampled sequences' new priorities.
  virtual RlUpdateInfo Update(ReplayBuffer* buffer, int64_t env_step, Rng* rng) = 0;
  /// Called after each training episode is collected, before it joins the buffer and before its updates
  /// (`env_step`: the steps taken so far, the episode included). An agent that learns from the episode
  /// itself (DiffTOP-RL's pg_schedule: episode) does so here and returns true with what it did in *info;
  /// the others return false.
  virtual bool EndEpisode(const RlEpisode& episode, int64_t env_step, RlUpdateInfo* info) {
    (void)episode, (void)env_step, (void)info;
    return false;
  }
  /// Updates applied so far (saved with the agent).
  virtual int64_t updates() const = 0;
  /// The whole learning state; Load restores it exactly (DataError for a checkpoint of another agent
  /// or other sizes).
  virtual void Save(CheckpointWriter* writer) const = 0;
  virtual void Load(const CheckpointReader& reader) = 0;
};

}  // namespace difftop
