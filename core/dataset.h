#pragma once
/// DemoDataset: a demonstration file (core/demo_file.h) held in memory, sampled as windows of
/// observations and chunks of actions for every learning policy (BC, BC-RNN, Diffusion, IBC, DiffTOP).
///
///   DemoDatasetOptions o;
///   o.obs_mode = "pointcloud";  o.n_obs = 2;  o.horizon = 16;  o.val_fraction = 0.1;  o.split_seed = 0;
///   DemoDataset data("demos/lift_cube_pc.h5", o);           // reads every episode once, here
///   ObsNormalizers norm = data.FitObsNormalizers(nn::Normalizer::Kind::kMeanStd);  // train split only
///   DemoBatch batch;
///   data.FillBatch(std::span(data.train_samples()).subspan(0, 64), &batch);   // no file I/O
///
/// Loading. The constructor reads the file once (ReadDemoEpisode per episode) and keeps, per episode, the
/// actions and the observation keys the mode needs:
///   state      -> agent_pos, object
///   rgb        -> agent_pos, rgb_<cam> for each camera in options.cameras (empty: every rgb_<cam> key of
///                 the file, sorted by name)
///   pointcloud -> agent_pos, points
/// Nothing is read from the file afterwards.
///
/// Samples. A sample is (episode e, step t) for every t in [0, T_e): the index t of the CURRENT
/// observation o_t, the one before action a_t (demo_file.h: obs[t] precedes actions[t]).
///  - observation window: o_{t - n_obs + 1} .. o_t, oldest first; indices below 0 repeat o_0 (the episode
///    start), as ChunkedPolicy does at run time.
///  - action chunk: a_t .. a_{t + H - 1}; indices past T - 1 repeat the last action a_{T-1} (Diffusion
///    Policy's padding). num_valid_actions = min(H, T - t) counts the real ones.
///  - next observations (only when FillBatch is asked for them): for k = 1 .. H the window ending at
///    o_{t + k}, with t + k clamped to T - 1 (the file stores no observation after the last action). These
///    are the targets of DiffTOP's latent-dynamics loss, d(z_{k-1}, a_{t+k-1}) ~ h(o_{t+k}). Window k is
///    real iff t + k <= T - 1; num_valid_next_obs = min(H, T - 1 - t) counts them, so a model can mask
///    the clamped ones.
///
/// Normalization. Actions in a file are already normalized to [-1, 1] by the controller's limits (the
/// action space of design.md: deltas divided by max_delta_*, the gripper command in [-1, 1]), so the
/// action normalizer is the IDENTITY (action_normalizer()): the limits normalizer of Diffusion Policy
/// would map [-1, 1] to itself. Low-dimensional observations (proprio, state) are normalized per
/// dimension with statistics fitted on the TRAIN split only (FitObsNormalizers). Batches hold raw values;
/// the model applies its normalizers (they travel with its checkpoint).
///
/// Split. Episodes (not samples) are split: a permutation of 0..E-1 drawn from Rng(split_seed); the
/// first n_val = round(val_fraction E) episodes (at least 1 when val_fraction > 0 and E >= 2, at most
/// E - 1) are the validation split; both lists are then sorted.
///
/// Errors. A missing file, an empty file (no demonstrations), a missing key for the mode, or a camera
/// that was not recorded throw DataError "<file>: <object>: ..." naming the key and saying how to
/// record it (`difftop demos --task <task> --obs <mode> --out <file>`). A NaN or infinite value in the
/// actions or a float observation of any episode, or an action beyond 1e6 in magnitude (they are
/// normalized to [-1, 1]), is a DataError naming the episode, the dataset, the step and the value:
///   "d.h5: /data/demo_3/obs/agent_pos: step 17 (row 17), value 2 is nan (the demonstration of seed 103)..."
///
/// Thread-safety: const methods may be called from several threads (FillBatch writes only its output).

#include <Eigen/Core>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "core/nn/normalizer.h"
#include "core/obs_batch.h"

namespace difftop {

struct DemoDatasetOptions {
  /// "state", "rgb" or "pointcloud".
  std::string obs_mode = "state";
  /// rgb: the cameras to load, in this order; empty = every rgb_<cam> key of the file, sorted by name.
  std::vector<std::string> cameras;
  /// Observations per window (>= 1) and actions per chunk (>= 1).
  int n_obs = 2;
  int horizon = 16;
  /// Fraction of episodes held out for validation, in [0, 1).
  double val_fraction = 0.1;
  uint64_t split_seed = 0;
  /// Load at most this many episodes (the first ones); 0 = all.
  int max_episodes = 0;
};

/// A sample: episode index (0-based, as in the file) and the step of its current observation.
struct SampleIndex {
  int episode = 0;
  int t = 0;
  bool operator==(const SampleIndex&) const = default;
};

/// The output of FillBatch for B samples, H = horizon, na = action_dim.
struct DemoBatch {
  /// Windows ending at each sample's t (core/obs_batch.h layouts), raw (not normalized).
  ObsBatch obs;
  /// (H na) x B: rows k na .. k na + na - 1 of column b hold a_{t + k} (normalized actions, [-1, 1]).
  Eigen::MatrixXf actions;
  /// Per sample, min(H, T - t): the chunk's actions that are real (not the repeated last action).
  std::vector<int> num_valid_actions;
  /// Only when FillBatch(..., with_next_obs = true): B H windows; window b H + k - 1 ends at o_{t+k}
  /// (clamped to T - 1), k = 1 .. H. Otherwise batch_size 0.
  ObsBatch next_obs;
  /// Per sample, min(H, T - 1 - t): the next-observation windows that are real (filled with next_obs).
  std::vector<int> num_valid_next_obs;
  /// The samples, in order.
  std::vector<SampleIndex> samples;
  int size() const { return static_cast<int>(samples.size()); }
};

class DemoDataset {
 public:
  /// Reads `path` (see the file comment). DataError on a missing / empty / foreign file or a missing key;
  /// std::invalid_argument on invalid options.
  DemoDataset(const std::string& path, const DemoDatasetOptions& options);

  const std::string& path() const { return path_; }
  /// Task name and resolved task YAML (env_meta) the file was recorded with.
  const std::string& task() const { return task_; }
  const std::string& env_meta() const { return env_meta_; }
  const DemoDatasetOptions& options() const { return options_; }
  const ObsDims& dims() const { return dims_; }
  int action_dim() const { return action_dim_; }
  int n_obs() const { return options_.n_obs; }
  int horizon() const { return options_.horizon; }

  int num_episodes() const { return static_cast<int>(episodes_.size()); }
  int episode_length(int e) const { return episodes_.at(e).length; }
  uint64_t episode_seed(int e) const { return episodes_.at(e).seed; }
  /// Episode indices of each split, ascending.
  const std::vector<int>& train_episodes() const { return train_episodes_; }
  const std::vector<int>& val_episodes() const { return val_episodes_; }
  /// Every sample of each split, by episode then t.
  const std::vector<SampleIndex>& train_samples() const { return train_samples_; }
  const std::vector<SampleIndex>& val_samples() const { return val_samples_; }

  /// Action a_t of episode e (action_dim values).
  Eigen::Map<const Eigen::VectorXf> action(int e, int t) const;

  /// The identity on action_dim rows: actions are already in [-1, 1] (see the file comment).
  nn::Normalizer action_normalizer() const { return nn::Normalizer::Identity(action_dim_); }
  /// Per-dimension statistics of proprio (and state, in "state" mode) over every step of the train
  /// episodes (all episodes when the train split would be empty). kIdentity gives identities.
  ObsNormalizers FitObsNormalizers(nn::Normalizer::Kind kind) const;

  /// Writes the samples' windows, chunks (and, if asked, next observations) into *batch, resizing its
  /// buffers only when the batch size changes. Throws std::out_of_range for a sample outside the data.
  void FillBatch(std::span<const SampleIndex> samples, DemoBatch* batch, bool with_next_obs = false) const;

 private:
  struct Episode {
    uint64_t seed = 0;
    int length = 0;
    std::vector<float> actions;             // T na
    std::vector<float> proprio;             // T P
    std::vector<float> state;               // T S ("state" mode)
    std::vector<std::vector<uint8_t>> rgb;  // per camera: T H W 3
    std::vector<float> points;              // T N R, each step R x N column-major
  };
  // Copies o_t of episode e into frame `frame` of window `sample` of *out.
  void CopyFrame(const Episode& ep, int t, int sample, int frame, ObsBatch* out) const;
  void CopyWindow(const Episode& ep, int t, int sample, ObsBatch* out) const;

  std::string path_, task_, env_meta_;
  DemoDatasetOptions options_;
  ObsDims dims_;
  int action_dim_ = 0;
  std::vector<Episode> episodes_;
  std::vector<int> train_episodes_, val_episodes_;
  std::vector<SampleIndex> train_samples_, val_samples_;
};

/// "state", "rgb", "pointcloud": the observation modes a dataset (and a policy) can use.
const std::vector<std::string>& ObservationModes();

}  // namespace difftop
