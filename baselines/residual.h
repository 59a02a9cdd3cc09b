#pragma once
/// Residual policy (the paper's "Residual + X" baseline): a frozen base policy X (bc, bc_rnn, diffusion:
/// any kind LoadBasePolicy accepts) plus an MLP that corrects X's action chunk:
///   B = clip(X's chunk, -1, 1),  delta = head([encoder(window); vec(B)]),
///   chunk = B + scale * delta,   action = clip(chunk, -1, 1)   (ChunkedPolicy clips what it executes).
/// The head's last Linear layer is zero-initialized (nn::Sequential::InitializeLayer with kZero), so an
/// untrained residual policy's delta is exactly 0 and it acts bit-identically to its base.
///
///   ResidualConfig config = LoadYamlFile<ResidualConfig>(DefaultPolicyConfigPath("residual"), "residual");
///   std::unique_ptr<ChunkedPolicy> base = LoadBasePolicy("runs/bc_lift");
///   DemoDataset data("demos.h5", ResidualDatasetOptions(config, *base));
///   ResidualPolicy policy(config, metadata, std::move(base), "runs/bc_lift");
///   policy.Train(data, run_options);   // caches the base's chunks, then RunTraining
///
/// Chunk compatibility: the residual takes the base's n_obs, horizon and n_action_steps (its encoder sees
/// the base's observation window, its delta has the base's chunk shape, and it predicts exactly when the
/// base would, which a recurrent base such as bc_rnn needs: one query per step, in order). Its config has
/// no chunk keys.
///
/// Input of the head: [z; vec(B)] with z = [features; proprio] (the residual's OWN encoder, its own
/// normalizers) and vec(B) the base chunk column by column (H na rows, DemoBatch::actions' layout).
/// Output: H na values (delta), through head.output_activation (tanh by default: |delta| <= 1).
///
/// Training: the base is frozen, so its chunk for every sample of the training data is computed once
/// before the first step (Train; per episode in order: base.Reset(episode seed), then PredictChunkFrom
/// on the window of each step t = 0 .. T - 1: what the base does when run along the demonstration) and
/// cached. Loss = mean over the batch, the H steps and the na components of (B + scale delta - a)^2
/// with the demonstrated chunk a (unclipped: a correction may still pull a saturated action back).
/// Flat parameters (TrainableModel): [encoder; head] of the residual only, "encoder.*" and "head.*".
///
/// Checkpoint directory: <dir>/checkpoint.h5 (metadata incl. base_kind, /networks/{encoder, head},
/// /normalizers) and the base's checkpoint directory in <dir>/base/ (copied, baselines/base_policy.h),
/// so Load and `difftop eval` need only <dir>. metadata.train_seeds holds the demonstrations' seeds and
/// the base's, since the policy as a whole has seen both.
///
/// Determinism: as its base (a stochastic base is Reset with the episode seed); the delta is a pure
/// function of the window and the base chunk. Not thread-safe.

#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "baselines/base_policy.h"
#include "baselines/policy_checkpoint.h"
#include "baselines/trainer.h"
#include "core/dataset.h"
#include "core/nn/sequential.h"
#include "core/policy.h"
#include "perception/encoders.h"

namespace difftop {

struct ResidualConfig {
  EncoderConfig encoder;
  /// The delta MLP; its last Linear layer starts at zero.
  nn::MlpConfig head{.hidden_dims = {256, 256}, .output_activation = nn::Activation::kTanh};
  /// action = clip(base + scale * delta).
  double scale = 0.5;
  nn::Normalizer::Kind obs_normalizer = nn::Normalizer::Kind::kMeanStd;
  TrainConfig train;

  template <class A>
  void Serialize(A* a) {
    a->Visit("encoder", &encoder);
    a->Visit("head", &head);
    a->Visit("scale", &scale, Constraint::Range(1e-6, 2.0));
    a->Visit("obs_normalizer", &obs_normalizer);
    a->Visit("train", &train);
  }
};

/// The dataset options the residual trains with over `base`: the mode, config's cameras, the base's n_obs
/// and horizon, and the split of config.train.
DemoDatasetOptions ResidualDatasetOptions(const ResidualConfig& config, const std::string& obs_mode,
                                          const ChunkedPolicy& base);

class ResidualPolicy final : public ChunkedPolicy, public TrainableModel {
 public:
  /// Takes ownership of the frozen `base`, whose observation mode and action_dim must equal metadata's
  /// (std::invalid_argument otherwise). base_dir: the checkpoint directory the base was loaded from, or
  /// empty for one that exists only in memory (Save and Train store it with SaveBaseBeside,
  /// baselines/base_policy.h).
  /// Networks initialized from Rng(config.train.seed), the head's last Linear layer zero.
  ResidualPolicy(const ResidualConfig& config, PolicyMetadata metadata, std::unique_ptr<ChunkedPolicy> base,
                 std::string base_dir = "");
  /// Reads <dir>/checkpoint.h5 and the base from <dir>/base (DataError if either is missing or foreign).
  static std::unique_ptr<ResidualPolicy> Load(const std::string& dir);

  /// Caches the base's chunks for every sample of `data` (see the file comment), fits the normalizers on
  /// the train split, then RunTraining. The data must have this policy's mode, dims, n_obs and horizon.
  TrainSummary Train(const DemoDataset& data, const TrainOptions& options);

  // Policy
  std::string kind() const override { return "residual"; }
  std::string observation_mode() const override { return metadata_.observation_mode; }
  int action_dim() const override { return metadata_.action_dim; }
  /// Writes <dir>/checkpoint.h5 and <dir>/base/ (see the constructor's base_dir).
  void Save(const std::string& dir) const override;

  // TrainableModel
  std::vector<nn::ParameterTensor> parameter_tensors() const override;
  nn::Vector<float> GetParameters() const override;
  void SetParameters(const nn::Vector<float>& theta) override;
  /// Needs the cached base chunks of the batch's samples (Train, or CacheBaseChunks).
  double Loss(const DemoBatch& batch, const nn::ForwardContext& ctx, nn::Vector<float>* grad) override;
  void WriteCheckpoint(CheckpointWriter* writer) const override;

  /// Computes the base's (clipped) chunk of every sample of `data` (Train does this first).
  void CacheBaseChunks(const DemoDataset& data);
  /// The cached chunk of (episode, t): (H na) values, DemoBatch::actions' layout.
  Eigen::Map<const Eigen::VectorXf> cached_base_chunk(const SampleIndex& sample) const;

  const ResidualConfig& config() const { return config_; }
  const PolicyMetadata& metadata() const { return metadata_; }
  const ChunkedPolicy& base() const { return *base_; }
  const Encoder<float>& encoder() const { return *encoder_; }
  const nn::Sequential<float>& head() const { return head_; }
  void set_normalizers(ObsNormalizers normalizers);

 protected:
  Eigen::MatrixXf PredictChunk(const std::deque<Observation>& history) override;
  /// Resets the base with the same seed.
  void OnReset(uint64_t seed) override;

 private:
  // [z; base chunks] -> delta (in head_ws_) for raw windows `obs` and clipped base chunks (H na) x B.
  const Eigen::MatrixXf& Forward(const ObsBatch& obs, const Eigen::MatrixXf& base_chunks,
                                 const nn::ForwardContext& ctx);

  ResidualConfig config_;
  PolicyMetadata metadata_;
  std::unique_ptr<ChunkedPolicy> base_;
  std::string base_dir_;
  std::unique_ptr<Encoder<float>> encoder_;
  nn::Sequential<float> head_;
  ObsNormalizers normalizers_;
  BaseChunkCache base_cache_;  // the base's chunks of the training samples
  // Workspaces (per call; reused).
  Encoder<float>::Workspace enc_ws_;
  nn::Sequential<float>::Workspace head_ws_;
  ObsBatch obs_, chunk_obs_;
  Eigen::MatrixXf z_, input_, base_batch_, dy_, dinput_, dz_;
  nn::Vector<float> grad_encoder_, grad_head_;
};

/// Metadata of a residual policy trained on `data` over a base trained on `base_train_seeds` (kind
/// "residual", mode, dims, action_dim, the demonstrations' seeds then the base's that are not among them).
PolicyMetadata MakeResidualMetadata(const ResidualConfig& config, const std::string& obs_mode,
                                    const DemoDataset& data, const std::vector<uint64_t>& base_train_seeds,
                                    const std::string& task_name, const std::string& task_config_yaml);

/// `difftop train --policy residual --base <dir>`: request.base_dir is required (ConfigError at --base
/// otherwise; and when the base was trained for another task or observation mode). Copies the base into
/// <out>/base/ and loads it from there (from base_dir when out_dir is empty), then trains as TrainBc does.
std::unique_ptr<ResidualPolicy> TrainResidual(const TrainRequest& request, TrainSummary* summary = nullptr);

}  // namespace difftop
