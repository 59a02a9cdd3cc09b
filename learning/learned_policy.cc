#include "learning/learned_policy.h"

#include <stdexcept>

#include "core/yaml_io.h"

namespace difftop {

LearnedPolicy::LearnedPolicy(Setup setup, PolicyMetadata&& metadata, BasePolicy&& base)
    : ChunkedPolicy(setup.n_obs, setup.horizon, setup.n_action_steps),
      setup_(std::move(setup)),
      metadata_(std::move(metadata)),
      base_(std::move(base)) {
  const std::string who = setup_.kind + " policy";
  metadata_.policy_kind = setup_.kind;
  metadata_.policy_config_yaml = setup_.config_yaml;
  if (metadata_.action_dim < 1) throw std::invalid_argument(who + ": metadata.action_dim must be positive");
  CheckValid(setup_.train, who + " (train)");
  if (base_ && (base_.policy->observation_mode() != metadata_.observation_mode ||
                base_.policy->action_dim() != metadata_.action_dim)) {
    throw std::invalid_argument(who + ": the base (" + base_.policy->kind() + ", " +
                                base_.policy->observation_mode() + ", action_dim " +
                                std::to_string(base_.policy->action_dim()) + ") does not fit the policy (" +
                                metadata_.observation_mode + ", action_dim " +
                                std::to_string(metadata_.action_dim) + ")");
  }
  normalizers_ = ObsNormalizers::Identity(metadata_.obs_dims);
}

void LearnedPolicy::Save(const std::string& dir) const {
  if (base_) SaveBaseBeside(*base_.policy, base_.dir, dir);
  SaveModelCheckpoint(*this, dir);
}

void LearnedPolicy::SetParameters(const nn::Vector<float>& theta) {
  groups_.Set(theta, setup_.kind + " policy: SetParameters");
}

void LearnedPolicy::WriteCheckpoint(CheckpointWriter* writer) const {
  WritePolicyMetadata(metadata_, writer);
  if (base_) writer->SetMetadata("base_kind", base_.policy->kind());
  groups_.Write(writer);
  WriteObsNormalizers(normalizers_, action_dim(), writer);
}

void LearnedPolicy::ReadCheckpoint(const CheckpointReader& reader) {
  groups_.Read(reader);
  set_normalizers(ReadObsNormalizers(reader, metadata_.obs_dims));
}

void LearnedPolicy::set_normalizers(ObsNormalizers normalizers) {
  normalizers.CheckFits(metadata_.obs_dims, setup_.kind + " policy: set_normalizers");
  normalizers_ = std::move(normalizers);
}

void LearnedPolicy::OnReset(uint64_t seed) {
  if (base_) base_.policy->Reset(seed);  // recurrent bases start their episode too
  OnEpisodeStart(seed);
}

TrainSummary LearnedPolicy::Train(const DemoDataset& data, const TrainOptions& options) {
  PrepareForTraining(data);
  if (base_ && !options.out_dir.empty()) SaveBaseBeside(*base_.policy, base_.dir, options.out_dir);
  return RunTraining(setup_.train, data, this, options);
}

void LearnedPolicy::PrepareForTraining(const DemoDataset& data) {
  const DemoDatasetOptions& want = setup_.dataset;
  if (data.options().obs_mode != observation_mode() || !(data.dims() == metadata_.obs_dims) ||
      data.action_dim() != action_dim() || data.n_obs() != want.n_obs || data.horizon() != want.horizon) {
    throw std::invalid_argument(setup_.kind + " policy: the dataset (mode " + data.options().obs_mode + ", n_obs " +
                                std::to_string(data.n_obs()) + ", horizon " + std::to_string(data.horizon()) +
                                ", action_dim " + std::to_string(data.action_dim()) +
                                ") does not fit the policy (mode " + observation_mode() + ", n_obs " +
                                std::to_string(want.n_obs) + ", horizon " + std::to_string(want.horizon) +
                                ", action_dim " + std::to_string(action_dim()) +
                                "): build it with the policy's DatasetOptions");
  }
  set_normalizers(data.FitObsNormalizers(setup_.obs_normalizer));
  PrepareTraining(data);
}

}  // namespace difftop
