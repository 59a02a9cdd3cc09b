#pragma once
/// The Policy extension point. BC, BC-RNN, Residual, IBC, Diffusion and DiffTOP all implement it; the
/// evaluator and the benchmark runner see only this interface and never special-case a policy.
///
///   std::unique_ptr<Policy> policy = Policies().Load("runs/bc_lift");   // apps/policies.h
///   policy->Reset(seed);
///   Observation obs = env.Reset(seed);
///   while (!done) { StepResult r = env.Step(policy->Act(obs)); ...; obs = r.observation; }
///
/// Action chunks and receding-horizon execution: most policies predict a chunk of `horizon` actions from
/// the last n_obs observations and execute its first n_action_steps before predicting again;
/// ChunkedPolicy implements that bookkeeping once.
///
/// Determinism: Act is a pure function of (the checkpoint, the seed given to Reset, the observations
/// since Reset). Stochastic policies (diffusion, IBC, CVAE sampling) draw from an Rng seeded by Reset.
/// Not thread-safe: one Policy per thread (or per evaluation worker process).

#include <Eigen/Core>
#include <cstdint>
#include <deque>
#include <memory>
#include <string>

#include "core/obs_batch.h"
#include "core/observation.h"

namespace difftop {

/// Counters a policy reports beside its actions (solver failures, fallbacks); merged into eval output.
struct PolicyStats {
  int64_t predictions = 0;         // chunk predictions made
  int64_t numerical_failures = 0;  // e.g. a NaN from the solver that fell back to the initial actions
  std::string last_failure;        // the reason of the last numerical failure
};

class Policy {
 public:
  virtual ~Policy() = default;
  /// Registry name: "bc", "bc_rnn", "residual", "ibc", "diffusion", "difftop".
  virtual std::string kind() const = 0;
  /// Observation mode the policy was trained on: "state", "rgb" or "pointcloud".
  virtual std::string observation_mode() const = 0;
  /// Starts an episode: clears histories and queues, seeds any sampling.
  virtual void Reset(uint64_t seed) = 0;
  /// The next action (action_dim() values in [-1, 1]).
  virtual Eigen::VectorXf Act(const Observation& obs) = 0;
  virtual int action_dim() const = 0;
  virtual PolicyStats stats() const { return {}; }
  /// Writes the policy to checkpoint directory `dir` (created if missing).
  virtual void Save(const std::string& dir) const = 0;
};

/// Receding-horizon execution of predicted chunks. Subclasses implement PredictChunk.
class ChunkedPolicy : public Policy {
 public:
  /// n_obs: observations per prediction (the oldest is repeated at the episode start); horizon: actions
  /// per predicted chunk; n_action_steps (1..horizon): how many of them run before predicting again.
  ChunkedPolicy(int n_obs, int horizon, int n_action_steps);
  void Reset(uint64_t seed) override;
  Eigen::VectorXf Act(const Observation& obs) override;
  int n_obs() const { return n_obs_; }
  int horizon() const { return horizon_; }
  int n_action_steps() const { return n_action_steps_; }

  /// The chunk this policy would predict from `history` (oldest first; only its last n_obs() entries
  /// are used, and the oldest is repeated if there are fewer). Lets another policy use this one as a
  /// frozen base (Residual, DiffTOP's initializer) without disturbing its own receding-horizon state.
  Eigen::MatrixXf PredictChunkFrom(const std::deque<Observation>& history);
  /// PredictChunkFrom for every window of a batch of raw (unnormalized) windows with `dims` (core/
  /// obs_batch.h layout, any n_obs): (horizon() * action_dim()) x B, rows k na .. k na + na - 1 of column b
  /// = action k of sample b's chunk (DemoBatch::actions' layout).
  Eigen::MatrixXf PredictChunks(const ObsBatch& windows, const ObsDims& dims);

 protected:
  /// Predicts an action chunk (action_dim() x horizon(), one column per step) from the last n_obs()
  /// observations, oldest first.
  virtual Eigen::MatrixXf PredictChunk(const std::deque<Observation>& history) = 0;
  /// Called by Reset with the episode seed (default: nothing).
  virtual void OnReset(uint64_t /*seed*/) {}

 private:
  int n_obs_, horizon_, n_action_steps_;
  std::deque<Observation> history_;
  Eigen::MatrixXf chunk_;
  int next_ = 0;
};

}  // namespace difftop
