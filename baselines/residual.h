#pragma once
/// Residual policy (the paper's "Residual + X" baseline): a frozen base policy X (bc, bc_rnn, diffusion:
/// any kind whose registry entry can serve as a base) plus an MLP that corrects X's action chunk:
///   B = clip(X's chunk, -1, 1),  delta = head([encoder(window); vec(B)]),
///   chunk = B + scale * delta,   action = clip(chunk, -1, 1)   (ChunkedPolicy clips what it executes).
/// The head's last Linear layer is zero-initialized (nn::Sequential::InitializeLayer with kZero), so an
/// untrained residual policy's delta is exactly 0 and it acts bit-identically to its base.
///
///   ResidualConfig config = LoadYamlFile<ResidualConfig>("baselines/configs/residual.yaml", "residual");
///   BasePolicy base = Policies().LoadBase("runs/bc_lift");             // apps/policies.h
///   DemoDataset data("demos.h5", ResidualPolicy::DatasetOptions(config, "state", base.policy.get()));
///   ResidualPolicy policy(config, metadata, std::move(base));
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
/// /normalizers) and the base's checkpoint directory in <dir>/base/ (copied, learning/base_policy.h),
/// so loading and `difftop eval` need only <dir>. metadata.train_seeds holds the demonstrations' seeds and
/// the base's, since the policy as a whole has seen both.
///
/// Determinism: as its base (a stochastic base is Reset with the episode seed); the delta is a pure
/// function of the window and the base chunk. Not thread-safe.

#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "core/dataset.h"
#include "core/nn/sequential.h"
#include "learning/learned_policy.h"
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

class ResidualPolicy final : public LearnedPolicy {
 public:
  using Config = ResidualConfig;
  static constexpr char kKind[] = "residual";
  /// The dataset the residual trains with over `base` (required: std::invalid_argument if null): the
  /// mode, config's cameras, the base's n_obs and horizon, and the split of config.train.
  static DemoDatasetOptions DatasetOptions(const ResidualConfig& config, const std::string& obs_mode,
                                           const ChunkedPolicy* base);
  /// A residual always corrects a frozen base.
  static bool UsesBase(const ResidualConfig&) { return true; }

  /// Takes ownership of the frozen `base` (required), whose observation mode and action_dim must equal
  /// metadata's (std::invalid_argument otherwise). Networks initialized from Rng(config.train.seed), the
  /// head's last Linear layer zero.
  ResidualPolicy(const ResidualConfig& config, PolicyMetadata metadata, BasePolicy base);

  // TrainableModel
  /// Needs the cached base chunks of the batch's samples (Train, or CacheBaseChunks).
  double Loss(const DemoBatch& batch, const nn::ForwardContext& ctx, nn::Vector<float>* grad) override;

  /// Computes the base's (clipped) chunk of every sample of `data` (Train does this first).
  void CacheBaseChunks(const DemoDataset& data);
  /// The cached chunk of (episode, t): (H na) values, DemoBatch::actions' layout.
  Eigen::Map<const Eigen::VectorXf> cached_base_chunk(const SampleIndex& sample) const;

  const ResidualConfig& config() const { return config_; }
  const Encoder<float>& encoder() const { return *encoder_; }
  const nn::Sequential<float>& head() const { return head_; }

 protected:
  Eigen::MatrixXf PredictChunk(const std::deque<Observation>& history) override;
  /// Caches the base's chunks of the training samples.
  void PrepareTraining(const DemoDataset& data) override;

 private:
  // [z; base chunks] -> delta (in head_ws_) for raw windows `obs` and clipped base chunks (H na) x B.
  const Eigen::MatrixXf& Forward(const ObsBatch& obs, const Eigen::MatrixXf& base_chunks,
                                 const nn::ForwardContext& ctx);

  ResidualConfig config_;
  std::unique_ptr<Encoder<float>> encoder_;
  nn::Sequential<float> head_;
  BaseChunkCache base_cache_;  // the base's chunks of the training samples
  // Workspaces (per call; reused).
  Encoder<float>::Workspace enc_ws_;
  nn::Sequential<float>::Workspace head_ws_;
  ObsBatch obs_, chunk_obs_;
  Eigen::MatrixXf z_, input_, base_batch_, dy_, dinput_, dz_;
  nn::Vector<float> grad_encoder_, grad_head_;
};

}  // namespace difftop
