#pragma once
/// Behaviour cloning (the ManiSkill / robomimic baseline): encoder (perception/encoders.h) + MLP head
/// predicting a chunk of H actions from a window of n_obs observations, trained with the mean squared
/// error to the demonstrated chunk.
///
///   BcConfig config = LoadYamlFile<BcConfig>(DefaultPolicyConfigPath("bc"), "bc");
///   DemoDataset data("demos.h5", BcDatasetOptions(config, "state"));
///   BcPolicy policy(config, MakeBcMetadata(config, "state", data, task_name, task_yaml));
///   policy.Train(data, run_options);                 // RunTraining + checkpoint in run_options.out_dir
///   std::unique_ptr<BcPolicy> same = BcPolicy::Load(run_options.out_dir);
///   same->Reset(seed);  Eigen::VectorXf a = same->Act(obs);   // receding horizon (ChunkedPolicy)
///
/// Model: z = encoder(normalize(window)) ([features; proprio], latent_dim rows); y = head(z), H na rows,
/// rows k na .. k na + na - 1 = action k of the chunk (DemoBatch::actions' layout), in the normalized
/// action space [-1, 1] (the action normalizer is the identity, core/dataset.h; ChunkedPolicy clips).
/// Loss = mean over the batch, the H steps and the na components of (y - a)^2 (padded steps, which repeat
/// the episode's last action, included as in Diffusion Policy).
/// Flat parameters (TrainableModel): [encoder; head], tensors "encoder.<i>.<name>" and "head.<i>.<name>".
///
/// Normalizers: proprio (and state) per config.obs_normalizer, fitted on the train split by Train (or set
/// with set_normalizers); identity until then.
///
/// Checkpoint (baselines/policy_checkpoint.h): metadata, /networks/encoder, /networks/head,
/// /normalizers/{proprio, state, action}. Load rebuilds the policy from the directory alone and acts
/// bit-identically to the saved one.
///
/// Determinism: PredictChunk is a pure function of the weights and the window (no sampling), so
/// episodes are reproducible for any seed. Not thread-safe (one policy per thread: it keeps workspaces).

#include <deque>
#include <memory>
#include <string>

#include "baselines/policy_checkpoint.h"
#include "baselines/trainer.h"
#include "core/dataset.h"
#include "core/nn/sequential.h"
#include "core/policy.h"
#include "perception/encoders.h"

namespace difftop {

struct BcConfig {
  EncoderConfig encoder;
  nn::MlpConfig head;
  int n_obs = 2;
  int horizon = 16;
  int n_action_steps = 8;
  /// Normalizer of proprio / state: "mean_std", "min_max" or "identity".
  nn::Normalizer::Kind obs_normalizer = nn::Normalizer::Kind::kMeanStd;
  TrainConfig train;

  template <class A>
  void Serialize(A* a) {
    a->Visit("encoder", &encoder);
    a->Visit("head", &head);
    a->Visit("n_obs", &n_obs, Constraint::Range(1, 64));
    a->Visit("horizon", &horizon, Constraint::Range(1, 256));
    a->Visit("n_action_steps", &n_action_steps, Constraint::Range(1, 256));
    a->Visit("obs_normalizer", &obs_normalizer);
    a->Visit("train", &train);
    a->Require(n_action_steps <= horizon, "n_action_steps (" + std::to_string(n_action_steps) +
                                              ") must not exceed horizon (" + std::to_string(horizon) + ")");
  }
};

/// The dataset options BC trains with: the mode, config's cameras, n_obs, horizon, and the split of
/// config.train (val_fraction, seed).
DemoDatasetOptions BcDatasetOptions(const BcConfig& config, const std::string& obs_mode);

class BcPolicy final : public ChunkedPolicy, public TrainableModel {
 public:
  /// Networks initialized from Rng(config.train.seed); metadata gives the observation mode, dims and
  /// action_dim (its policy_kind and policy_config_yaml are set here).
  BcPolicy(const BcConfig& config, PolicyMetadata metadata);
  /// Reads <dir>/checkpoint.h5 (DataError if it is missing, of another kind, or does not fit its config).
  static std::unique_ptr<BcPolicy> Load(const std::string& dir);

  /// Fits the normalizers on data's train split, then RunTraining (baselines/trainer.h). The data must
  /// have this policy's observation mode and dims (std::invalid_argument otherwise).
  TrainSummary Train(const DemoDataset& data, const TrainOptions& options);

  // Policy
  std::string kind() const override { return "bc"; }
  std::string observation_mode() const override { return metadata_.observation_mode; }
  int action_dim() const override { return metadata_.action_dim; }
  void Save(const std::string& dir) const override;

  // TrainableModel
  std::vector<nn::ParameterTensor> parameter_tensors() const override;
  nn::Vector<float> GetParameters() const override;
  void SetParameters(const nn::Vector<float>& theta) override;
  double Loss(const DemoBatch& batch, const nn::ForwardContext& ctx, nn::Vector<float>* grad) override;
  void WriteCheckpoint(CheckpointWriter* writer) const override;

  /// Predicted chunks (H na) x B for a batch of raw (unnormalized) windows, evaluation mode.
  const Eigen::MatrixXf& Predict(const ObsBatch& obs);

  const BcConfig& config() const { return config_; }
  const PolicyMetadata& metadata() const { return metadata_; }
  const Encoder<float>& encoder() const { return *encoder_; }
  const nn::Sequential<float>& head() const { return head_; }
  const ObsNormalizers& normalizers() const { return normalizers_; }
  void set_normalizers(ObsNormalizers normalizers);

 protected:
  Eigen::MatrixXf PredictChunk(const std::deque<Observation>& history) override;

 private:
  // Normalized copy of `obs` -> z_ -> head output (in head_ws_).
  const Eigen::MatrixXf& Forward(const ObsBatch& obs, const nn::ForwardContext& ctx);

  BcConfig config_;
  PolicyMetadata metadata_;
  std::unique_ptr<Encoder<float>> encoder_;
  nn::Sequential<float> head_;
  ObsNormalizers normalizers_;
  // Workspaces (per call; reused).
  Encoder<float>::Workspace enc_ws_;
  nn::Sequential<float>::Workspace head_ws_;
  ObsBatch obs_, chunk_obs_;
  Eigen::MatrixXf z_, dy_, dz_;
  nn::Vector<float> grad_encoder_, grad_head_;
};

/// Metadata of a BC policy trained on `data` (kind "bc", mode, dims, action_dim, the episodes' seeds).
PolicyMetadata MakeBcMetadata(const BcConfig& config, const std::string& obs_mode, const DemoDataset& data,
                              const std::string& task_name, const std::string& task_config_yaml);

/// `difftop train --policy bc`: loads the config (request.config_path or the default), applies the
/// overrides, reads the demonstrations (ConfigError if they were recorded for another task), trains
/// into request.out_dir (config.yaml, task.yaml, train_log.jsonl, checkpoint.h5) and returns the policy.
std::unique_ptr<BcPolicy> TrainBc(const TrainRequest& request, TrainSummary* summary = nullptr);

}  // namespace difftop
