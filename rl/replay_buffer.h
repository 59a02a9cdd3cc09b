#pragma once
/// The replay buffer of the online RL loop (rl/online_loop.h): whole episodes, sampled as sequences of
/// `horizon` steps for TD-MPC's latent-consistency, reward and value losses over the horizon.
///
///   ReplayBuffer buffer(dims, /*action_dim=*/3, /*capacity_steps=*/100000);
///   buffer.Add(std::move(episode));                  // after each episode
///   SequenceBatch batch;
///   buffer.Sample(/*batch_size=*/256, /*horizon=*/5, &rng, &batch);
///
/// An episode holds T transitions as the agent saw them (after action repeat): T + 1 observations (one
/// ObsBatch sample each, n_obs = 1, in time order), T actions and T rewards (reward t follows action t).
/// A start is (episode e, step t) with t + horizon <= T_e, so each sequence stays inside one episode;
/// episodes shorter than the horizon are kept but never sampled. Episode ends are time limits, never
/// terminal states (as TD-MPC on DeepMind Control): values always bootstrap.
///
/// Sampling is uniform over the starts, or prioritized (ReplaySampling with per.alpha > 0: TD-MPC's
/// reference, Schaul et al. 2016's proportional variant) over the starts of the one horizon the buffer
/// was built for:
///   - every valid start has a priority p; an added episode's starts get the largest priority in the
///     buffer (1 in a buffer without one), its last horizon - 1 steps (no valid start) none;
///   - start i is drawn (with replacement) with probability P(i) = p_i^alpha / sum_j p_j^alpha, its
///     importance weight is w_i = (N P(i))^-beta / max_b w_b (N: the valid starts; max over the batch);
///   - UpdatePriorities(starts, td) sets p = min(td, 1e4) + 1e-6 (the agent passes the TD errors of
///     the sampled sequences);
///   - a PriorityTree (rl/priority_tree.h) over a ring of step slots makes sampling and updates
///     O(log n); eviction sets the evicted episode's slots to 0; the ring grows (doubling) when the
///     stored steps outgrow it.
/// alpha 0 is the uniform sampler itself (no tree, the same draws).
///
/// Capacity: once the stored transitions exceed capacity_steps, the oldest episodes are dropped (FIFO).
/// Observation modes: state and rgb (proprio, state, images); point clouds are not stored.
/// Save / Load write and read the whole buffer as one HDF5 group (concatenated frames, and the priorities
/// with the ring's layout), so a resumed run samples exactly what the uninterrupted one would have.

#include <Eigen/Core>
#include <cstdint>
#include <deque>
#include <vector>

#include "core/h5.h"
#include "core/obs_batch.h"
#include "core/rng.h"
#include "core/yaml_io.h"
#include "rl/priority_tree.h"

namespace difftop {

struct RlEpisode {
  ObsBatch obs;             // batch_size = T + 1 frames, n_obs = 1
  Eigen::MatrixXf actions;  // action_dim x T, in [-1, 1]
  Eigen::VectorXf rewards;  // T
  int length() const { return static_cast<int>(actions.cols()); }
};

/// Prioritized experience replay's two exponents (the config's train.per; TD-MPC's reference: alpha 0.6,
/// beta 0.4). alpha 0: uniform sampling.
struct PerConfig {
  double alpha = 0.0;
  double beta = 0.4;
  bool enabled() const { return alpha > 0.0; }

  template <class A>
  void Serialize(A* a) {
    a->Visit("alpha", &alpha, Constraint::Range(0.0, 1.0));
    a->Visit("beta", &beta, Constraint::Range(0.0, 1.0));
  }
};

/// How an agent samples the buffer (RlAgent::replay_sampling): sequences of `horizon` steps, prioritized
/// when per.enabled().
struct ReplaySampling {
  PerConfig per;
  int horizon = 1;
};

/// B sequences of H steps: obs[k] (k = 0..H) holds the k-th observation of every sequence (B samples),
/// actions[k] and rewards[k] (k = 0..H-1) the k-th action (A x B) and reward (1 x B). `starts` names each
/// sequence's start (for ReplayBuffer::UpdatePriorities); `weights` (1 x B) holds the importance weights
/// of prioritized sampling and is empty for uniform sampling (every weight 1). Double batches exist for
/// the finite-difference tests of the losses (rl/tdmpc_model.h).
template <class T>
struct SequenceBatchT {
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  std::vector<ObsBatchT<T>> obs;
  std::vector<Matrix> actions;
  std::vector<Matrix> rewards;
  std::vector<int64_t> starts;
  Matrix weights;
  int batch_size() const { return actions.empty() ? 0 : static_cast<int>(actions[0].cols()); }
  int horizon() const { return static_cast<int>(actions.size()); }
};
using SequenceBatch = SequenceBatchT<float>;

/// One sample of ObsBatch `src` (n_obs = 1) copied into sample `dst_index` of `dst` (shaped for `dims`).
void CopyObsSample(const ObsBatch& src, int src_index, const ObsDims& dims, int dst_index, ObsBatch* dst);

class ReplayBuffer {
 public:
  /// Throws std::invalid_argument for action_dim < 1, capacity_steps < 1, dims with point clouds, or a
  /// sampling that breaks PerConfig's ranges or has horizon < 1.
  ReplayBuffer(ObsDims dims, int action_dim, int64_t capacity_steps, ReplaySampling sampling = {});

  /// Appends an episode; std::invalid_argument when its shapes do not match (obs frames = T + 1, actions
  /// action_dim x T, rewards T, the obs fields of dims) or it holds a non-finite reward or action.
  void Add(RlEpisode episode);
  int num_episodes() const { return static_cast<int>(episodes_.size()); }
  int64_t num_steps() const { return num_steps_; }
  const RlEpisode& episode(int i) const { return episodes_[i]; }
  /// Sequence starts of `horizon` steps available (the sampling population).
  int64_t NumStarts(int horizon) const;
  /// `batch_size` sequences drawn with replacement from the NumStarts(horizon) starts, uniformly or, when
  /// prioritized(), by priority with their importance weights (horizon must then be sampling().horizon:
  /// std::invalid_argument otherwise); std::logic_error when there are no starts. Allocates only when
  /// out's shapes change.
  void Sample(int batch_size, int horizon, Rng* rng, SequenceBatch* out) const;

  bool prioritized() const { return sampling_.per.enabled(); }
  const ReplaySampling& sampling() const { return sampling_; }
  /// Prioritized: start starts[b] (from Sample) gets priority min(td_errors(b), 1e4) + 1e-6 (in batch
  /// order: a start drawn twice keeps its last value). std::logic_error when not prioritized;
  /// std::invalid_argument for a start no longer stored, sizes that differ or a NaN or negative error.
  void UpdatePriorities(const std::vector<int64_t>& starts, const Eigen::VectorXd& td_errors);
  /// The id of step t of episode e (what SequenceBatch::starts holds; ids run on as episodes arrive).
  int64_t step_id(int e, int t) const { return first_ids_[e] + t; }
  /// The priority of start (episode e, step t) (0 when it is no valid start); prioritized only.
  double Priority(int e, int t) const;
  /// The probability that one draw picks start (e, t); prioritized only.
  double Probability(int e, int t) const;

  /// Writes the buffer under `group` (datasets lengths, actions, rewards, proprio, state, rgb_<camera>;
  /// prioritized: priorities (one per stored step, float64) and priority_ring (oldest step id, slots,
  /// horizon)).
  void Save(const h5::Group& group) const;
  /// Replaces the contents with what Save wrote; DataError naming the dataset when it does not fit
  /// this buffer's dims and action_dim (or, prioritized, its horizon, or holds no priorities). A uniform
  /// buffer ignores saved priorities.
  void Load(const h5::Group& group);

  const ObsDims& dims() const { return dims_; }
  int action_dim() const { return action_dim_; }

 private:
  void Evict();
  // Episode and step of start number `k` (0 <= k < NumStarts(horizon)).
  std::pair<int, int> Locate(int64_t k, int horizon) const;
  // Episode and step of the step with id `id` (a stored one).
  std::pair<int, int> LocateId(int64_t id) const;
  void CopySequence(int e, int t, int horizon, int b, SequenceBatch* out) const;
  void ShapeBatch(int batch_size, int horizon, SequenceBatch* out) const;
  void SampleUniform(int batch_size, int horizon, Rng* rng, SequenceBatch* out) const;
  void SamplePrioritized(int batch_size, Rng* rng, SequenceBatch* out) const;
  // Prioritized: the ring slot of step `id`; the ring's growth to hold `steps` stored steps.
  int64_t Slot(int64_t id) const { return id & (tree_.leaves() - 1); }
  void Reserve(int64_t steps);
  void CheckPrioritized(const char* who) const;
  void SavePriorities(const h5::Group& group) const;

  ObsDims dims_;
  int action_dim_;
  int64_t capacity_steps_;
  ReplaySampling sampling_;
  std::deque<RlEpisode> episodes_;
  // Every stored step has an id (ids run on over the whole run); first_ids_[e] is episode e's step 0.
  std::deque<int64_t> first_ids_;
  int64_t next_id_ = 0;
  int64_t num_steps_ = 0;
  PriorityTree tree_;  // prioritized: slot Slot(id) holds step id's priority (0 if it starts no sequence)
};

}  // namespace difftop
