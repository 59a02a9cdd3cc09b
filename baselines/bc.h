#pragma once
/// Behaviour cloning (the ManiSkill / robomimic baseline): encoder (perception/encoders.h) + MLP head
/// predicting a chunk of H actions from a window of n_obs observations, trained with the mean squared
/// error to the demonstrated chunk.
///
///   BcConfig config = LoadYamlFile<BcConfig>("baselines/configs/bc.yaml", "bc");
///   DemoDataset data("demos.h5", BcPolicy::DatasetOptions(config, "state"));
///   BcPolicy policy(config, MakePolicyMetadata("bc", "", "state", data, task_name, task_yaml));
///   policy.Train(data, run_options);                 // RunTraining + checkpoint in run_options.out_dir
///   std::unique_ptr<LearnedPolicy> same = Policies().Load(run_options.out_dir);   // apps/policies.h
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
/// Checkpoint (learning/learned_policy.h): metadata, /networks/encoder, /networks/head,
/// /normalizers/{proprio, state, action}. Loading rebuilds the policy from the directory alone and acts
/// bit-identically to the saved one.
///
/// Determinism: PredictChunk is a pure function of the weights and the window (no sampling), so
/// episodes are reproducible for any seed. Not thread-safe (one policy per thread: it keeps workspaces).

#include <deque>
#include <memory>
#include <string>

#include "core/dataset.h"
#include "core/nn/sequential.h"
#include "learning/learned_policy.h"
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

class BcPolicy final : public LearnedPolicy {
 public:
  using Config = BcConfig;
  static constexpr char kKind[] = "bc";
  /// The dataset BC trains with: the mode, config's cameras, n_obs, horizon, and the split of
  /// config.train (val_fraction, seed).
  static DemoDatasetOptions DatasetOptions(const BcConfig& config, const std::string& obs_mode,
                                           const ChunkedPolicy* base = nullptr);

  /// Networks initialized from Rng(config.train.seed); metadata gives the observation mode, dims and
  /// action_dim (its policy_kind and policy_config_yaml are set here). BC takes no base.
  BcPolicy(const BcConfig& config, PolicyMetadata metadata, BasePolicy base = {});

  // TrainableModel
  double Loss(const DemoBatch& batch, const nn::ForwardContext& ctx, nn::Vector<float>* grad) override;

  /// Predicted chunks (H na) x B for a batch of raw (unnormalized) windows, evaluation mode.
  const Eigen::MatrixXf& Predict(const ObsBatch& obs);

  const BcConfig& config() const { return config_; }
  const Encoder<float>& encoder() const { return *encoder_; }
  const nn::Sequential<float>& head() const { return head_; }

 protected:
  Eigen::MatrixXf PredictChunk(const std::deque<Observation>& history) override;

 private:
  // Normalized copy of `obs` -> z_ -> head output (in head_ws_).
  const Eigen::MatrixXf& Forward(const ObsBatch& obs, const nn::ForwardContext& ctx);

  BcConfig config_;
  std::unique_ptr<Encoder<float>> encoder_;
  nn::Sequential<float> head_;
  // Workspaces (per call; reused).
  Encoder<float>::Workspace enc_ws_;
  nn::Sequential<float>::Workspace head_ws_;
  ObsBatch obs_, chunk_obs_;
  Eigen::MatrixXf z_, dy_, dz_;
  nn::Vector<float> grad_encoder_, grad_head_;
};

}  // namespace difftop
