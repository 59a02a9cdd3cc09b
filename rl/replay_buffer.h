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
/// Sampling is uniform over every start (episode e, step t) with t + horizon <= T_e, so each sequence
/// stays inside one episode; episodes shorter than the horizon are kept but never sampled. Episode ends
/// are time limits, never terminal states (as TD-MPC on DeepMind Control): values always bootstrap.
///
/// Capacity: once the stored transitions exceed capacity_steps, the oldest episodes are dropped (FIFO).
/// Observation modes: state and rgb (proprio, state, images); point clouds are not stored.
/// Save / Load write and read the whole buffer as one HDF5 group (concatenated frames), so a resumed run
/// samples exactly what the uninterrupted one would have.

#include <Eigen/Core>
#include <cstdint>
#include <deque>
#include <vector>

#include "core/h5.h"
#include "core/obs_batch.h"
#include "core/rng.h"

namespace difftop {

struct RlEpisode {
  ObsBatch obs;             // batch_size = T + 1 frames, n_obs = 1
  Eigen::MatrixXf actions;  // action_dim x T, in [-1, 1]
  Eigen::VectorXf rewards;  // T
  int length() const { return static_cast<int>(actions.cols()); }
};

/// B sequences of H steps: obs[k] (k = 0..H) holds the k-th observation of every sequence (B samples),
/// actions[k] and rewards[k] (k = 0..H-1) the k-th action (A x B) and reward (1 x B). Double batches
/// exist for the finite-difference tests of the losses (rl/tdmpc_model.h).
template <class T>
struct SequenceBatchT {
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  std::vector<ObsBatchT<T>> obs;
  std::vector<Matrix> actions;
  std::vector<Matrix> rewards;
  int batch_size() const { return actions.empty() ? 0 : static_cast<int>(actions[0].cols()); }
  int horizon() const { return static_cast<int>(actions.size()); }
};
using SequenceBatch = SequenceBatchT<float>;

/// One sample of ObsBatch `src` (n_obs = 1) copied into sample `dst_index` of `dst` (shaped for `dims`).
void CopyObsSample(const ObsBatch& src, int src_index, const ObsDims& dims, int dst_index, ObsBatch* dst);

class ReplayBuffer {
 public:
  /// Throws std::invalid_argument for action_dim < 1, capacity_steps < 1 or dims with point clouds.
  ReplayBuffer(ObsDims dims, int action_dim, int64_t capacity_steps);

  /// Appends an episode; std::invalid_argument when its shapes do not match (obs frames = T + 1, actions
  /// action_dim x T, rewards T, the obs fields of dims) or it holds a non-finite reward or action.
  void Add(RlEpisode episode);
  int num_episodes() const { return static_cast<int>(episodes_.size()); }
  int64_t num_steps() const { return num_steps_; }
  const RlEpisode& episode(int i) const { return episodes_[i]; }
  /// Sequence starts of `horizon` steps available (the sampling population).
  int64_t NumStarts(int horizon) const;
  /// `batch_size` sequences drawn uniformly (with replacement) from the NumStarts(horizon) starts;
  /// std::logic_error when there are none. Allocates only when out's shapes change.
  void Sample(int batch_size, int horizon, Rng* rng, SequenceBatch* out) const;

  /// Writes the buffer under `group` (datasets lengths, actions, rewards, proprio, state, rgb_<camera>).
  void Save(const h5::Group& group) const;
  /// Replaces the contents with what Save wrote; DataError naming the dataset when it does not fit
  /// this buffer's dims and action_dim.
  void Load(const h5::Group& group);

  const ObsDims& dims() const { return dims_; }
  int action_dim() const { return action_dim_; }

 private:
  void Evict();
  // Episode and step of start number `k` (0 <= k < NumStarts(horizon)).
  std::pair<int, int> Locate(int64_t k, int horizon) const;

  ObsDims dims_;
  int action_dim_;
  int64_t capacity_steps_;
  std::deque<RlEpisode> episodes_;
  int64_t num_steps_ = 0;
};

}  // namespace difftop
