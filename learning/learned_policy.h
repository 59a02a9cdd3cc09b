#pragma once
/// LearnedPolicy: the body every trained policy shares (BC, BC-RNN, Residual, IBC, Diffusion, DiffTOP),
/// so that a policy class holds only its networks, its Loss and its PredictChunk.
///
/// It implements, once:
///  - Policy: kind(), observation_mode(), action_dim() from the metadata; Save (the checkpoint, and the
///    frozen base beside it).
///  - TrainableModel: the flat parameter vector from named parameter groups (learning/
///    parameter_groups.h), WriteCheckpoint / ReadCheckpoint (metadata, every group under /networks, the
///    observation normalizers), the checkpoint layout of learning/policy_checkpoint.h.
///  - Train: checks that the dataset fits the policy, fits the observation normalizers on the train
///    split, runs the policy's PrepareTraining hook (e.g. caching a base's chunks), saves the base
///    beside the output directory, then the shared training loop (learning/trainer.h).
///  - A frozen base (Residual, IBC+X, DiffTOP+X): held, reset with the policy, saved beside it.
///
/// A policy class (see docs/adding_a_policy.md for a walk-through):
///
///   class BcPolicy final : public LearnedPolicy {
///    public:
///     using Config = BcConfig;                       // typed YAML config with a `train` section
///     static constexpr char kKind[] = "bc";           // its registry name
///     /// The demonstrations it trains on (observation mode, cameras, n_obs, horizon, split).
///     static DemoDatasetOptions DatasetOptions(const Config& c, const std::string& obs_mode,
///                                              const ChunkedPolicy* base);
///     BcPolicy(const Config& config, PolicyMetadata metadata, BasePolicy base = {});
///     double Loss(const DemoBatch& batch, const nn::ForwardContext& ctx, nn::Vector<float>* grad) override;
///    protected:
///     Eigen::MatrixXf PredictChunk(const std::deque<Observation>& history) override;
///   };
///
///   BcPolicy::BcPolicy(const Config& c, PolicyMetadata m, BasePolicy base)
///       : LearnedPolicy({kKind, ToYaml(c), DatasetOptions(c, m.observation_mode, nullptr), c.n_obs,
///                        c.horizon, c.n_action_steps, c.train, c.obs_normalizer}, std::move(m), std::move(base)) {
///     ... build encoder_ and head_ ...
///     AddParameterGroup("encoder", encoder_.get());    // in the order of the flat vector
///     AddParameterGroup("head", &head_);
///   }
///
/// Policies that train on a frozen base also declare, as static members (all optional):
///   static bool UsesBase(const Config&);               // true: `train` needs --base
///   static std::string AdoptBase(Config*);             // --base given, UsesBase false: set the config up
///                                                      // to use it ("" on success) or say why it cannot
///   static std::string BaseMismatch(const Config&, const ChunkedPolicy& base);  // "" if the base fits
/// learning/registry.h turns such a class into a registry entry (Entry<P>) with generic Load and Train.
///
/// Not copyable or movable (the parameter groups point at the policy's own members). Not thread-safe:
/// one policy per thread, as every Policy.

#include <memory>
#include <string>

#include "core/dataset.h"
#include "core/nn/normalizer.h"
#include "learning/base_policy.h"
#include "learning/parameter_groups.h"
#include "learning/policy.h"
#include "learning/policy_checkpoint.h"
#include "learning/trainer.h"

namespace difftop {

class LearnedPolicy : public ChunkedPolicy, public TrainableModel {
 public:
  /// What the shared body needs to know of a policy, from its config.
  struct Setup {
    std::string kind;         // registry name (Policy::kind())
    std::string config_yaml;  // the resolved policy config (stored in the checkpoint's metadata)
    DemoDatasetOptions dataset;  // the demonstrations Train accepts (mode, n_obs, horizon)
    int n_obs = 1, horizon = 1, n_action_steps = 1;  // receding-horizon execution (ChunkedPolicy)
    TrainConfig train;
    nn::Normalizer::Kind obs_normalizer = nn::Normalizer::Kind::kMeanStd;
  };

  LearnedPolicy(const LearnedPolicy&) = delete;
  LearnedPolicy& operator=(const LearnedPolicy&) = delete;

  // Policy
  std::string kind() const final { return metadata_.policy_kind; }
  std::string observation_mode() const final { return metadata_.observation_mode; }
  int action_dim() const final { return metadata_.action_dim; }
  /// <dir>/checkpoint.h5 (metadata, parameter groups, normalizers) and, with a base, <dir>/base/.
  void Save(const std::string& dir) const final;

  // TrainableModel
  std::vector<nn::ParameterTensor> parameter_tensors() const final { return groups_.tensors(); }
  nn::Vector<float> GetParameters() const final { return groups_.Get(); }
  void SetParameters(const nn::Vector<float>& theta) final;
  void WriteCheckpoint(CheckpointWriter* writer) const final;
  /// Reads every parameter group and the normalizers of a checkpoint written by WriteCheckpoint
  /// (DataError naming the tensor when one is missing or of another shape).
  void ReadCheckpoint(const CheckpointReader& reader);

  /// Fits the normalizers on data's train split, PrepareTraining(data), saves the base beside
  /// options.out_dir, then RunTraining (learning/trainer.h). std::invalid_argument when the dataset does
  /// not fit (observation mode, sizes, action_dim, n_obs, horizon of Setup::dataset).
  TrainSummary Train(const DemoDataset& data, const TrainOptions& options);
  /// What Train does before the loop: checks that the dataset fits, fits the normalizers on its train
  /// split and runs PrepareTraining (e.g. caching a base's chunks). For driving the loop's steps directly
  /// (TrainingSteps in learning/trainer.h: the training-step benchmarks).
  void PrepareForTraining(const DemoDataset& data);

  const PolicyMetadata& metadata() const { return metadata_; }
  const ObsNormalizers& normalizers() const { return normalizers_; }
  /// std::invalid_argument if they do not fit the metadata's observation sizes.
  void set_normalizers(ObsNormalizers normalizers);
  /// The frozen base (nullptr for a policy without one).
  const ChunkedPolicy* base() const { return base_.policy.get(); }
  const ParameterGroups& parameter_groups() const { return groups_; }

 protected:
  /// Checks the metadata (action_dim >= 1) and the training config (CheckValid); the normalizers start
  /// as identities. A base, if given, must observe the same mode and act in the same action space.
  /// (Rvalue references, so that a derived constructor may compute `setup` from the same metadata and
  /// base it passes with std::move: nothing is moved before the body runs.)
  LearnedPolicy(Setup setup, PolicyMetadata&& metadata, BasePolicy&& base);

  /// Appends a parameter group (in the order of the flat vector); `part` is a member of the policy.
  template <class Part>
  void AddParameterGroup(std::string name, Part* part) {
    groups_.Add(std::move(name), part);
  }
  /// Replaces the resolved config stored in the metadata (for policies that complete their config in
  /// the constructor, e.g. DiffTOP's latent sizes).
  void set_config_yaml(std::string yaml) { metadata_.policy_config_yaml = std::move(yaml); }

  /// Called by Train after the normalizers are fitted, before the first step (default: nothing).
  virtual void PrepareTraining(const DemoDataset& /*data*/) {}
  /// Called by Reset after the base (if any) was reset with the same seed (default: nothing).
  virtual void OnEpisodeStart(uint64_t /*seed*/) {}

  ChunkedPolicy* mutable_base() { return base_.policy.get(); }
  const Setup& setup() const { return setup_; }

 private:
  void OnReset(uint64_t seed) final;

  Setup setup_;
  PolicyMetadata metadata_;
  BasePolicy base_;
  ObsNormalizers normalizers_;
  ParameterGroups groups_;
};

}  // namespace difftop
