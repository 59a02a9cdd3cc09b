#pragma once
/// Frozen base policies: policies that build on another one (Residual, DiffTOP's initializer,
/// IBC+Diffusion) load it from its checkpoint directory through the policy registry
/// (PolicyRegistry::LoadBase, learning/registry.h: any policy whose entry says it can serve as a base)
/// and query it with ChunkedPolicy::PredictChunkFrom. Training a dependent policy copies the base's
/// checkpoint directory into <dir>/base/, so the dependent checkpoint is self-contained (eval needs only
/// its directory).
///
/// Recurrent bases (bc_rnn, baselines/bc_rnn.h) keep state across predictions: every PredictChunkFrom
/// is their next step since Reset, so a dependent resets the base with its own Reset and queries it
/// exactly once per prediction, in order (with the base's horizon 1, once per environment step).

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/dataset.h"
#include "learning/policy.h"

namespace difftop {

/// A frozen base policy and the checkpoint directory it was loaded from ("" for one that exists only in
/// memory; SaveBaseBeside then saves it).
struct BasePolicy {
  std::unique_ptr<ChunkedPolicy> policy;
  std::string dir;
  explicit operator bool() const { return policy != nullptr; }
};
/// The frozen base's chunk for every (episode, t) of a training set, computed exactly as at test time:
/// the base is Reset with the episode's seed and queried once per step, in order, on the window of the
/// dataset that ends at o_t (what recurrent bases need; stateless ones give the same as querying each
/// window alone). Chunks are clipped to the action box [-1, 1] and stored as (base horizon * na) values
/// in DemoBatch::actions' layout (step-major), so a dependent with a shorter horizon H takes the first
/// H * na values.
class BaseChunkCache {
 public:
  /// Queries `base` over every step of every episode of `data` (the base must observe data's mode).
  void Fill(ChunkedPolicy* base, const DemoDataset& data);
  /// The cached chunk of `sample`; std::out_of_range if it is not in the filled dataset.
  Eigen::Map<const Eigen::VectorXf> chunk(const SampleIndex& sample) const;
  bool empty() const { return chunks_.cols() == 0; }

 private:
  Eigen::MatrixXf chunks_;  // column episode_offset_[e] + t
  std::vector<int> episode_offset_, episode_length_;
};

/// Copies every file of checkpoint directory `from` into `to` (created; replaced if it exists).
void CopyCheckpointDir(const std::string& from, const std::string& to);

/// The one way a dependent keeps its base beside its own checkpoint (Residual, IBC+X and DiffTOP all
/// use these two):
///  - StageBaseDir, in TrainX(request): copies the base's checkpoint directory `base_dir` into
///    <out_dir>/base/ (unless it is that directory already) and returns the directory to load the base
///    from (`base_dir` itself when out_dir is empty).
///  - SaveBaseBeside, in Save(dir) and at the start of Train (so that the checkpoints training writes
///    into its out_dir load on their own): makes <dir>/base/ hold the base. Nothing if <dir>/base/ is
///    `source_dir` (the directory the base was loaded from), a copy of `source_dir` if it is set (the
///    base's files as trained, byte for byte), else base.Save(<dir>/base).
std::string StageBaseDir(const std::string& base_dir, const std::string& out_dir);
void SaveBaseBeside(const ChunkedPolicy& base, const std::string& source_dir, const std::string& dir);

}  // namespace difftop
