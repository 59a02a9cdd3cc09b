#include "baselines/bc.h"

#include <stdexcept>

#include "core/errors.h"
#include "core/paths.h"
#include "core/yaml_io.h"

namespace difftop {

DemoDatasetOptions BcDatasetOptions(const BcConfig& config, const std::string& obs_mode) {
  DemoDatasetOptions o;
  o.obs_mode = obs_mode;
  o.cameras = config.encoder.cameras;
  o.n_obs = config.n_obs;
  o.horizon = config.horizon;
  o.val_fraction = config.train.val_fraction;
  o.split_seed = config.train.seed;
  return o;
}

PolicyMetadata MakeBcMetadata(const BcConfig& config, const std::string& obs_mode, const DemoDataset& data,
                              const std::string& task_name, const std::string& task_config_yaml) {
  return MakePolicyMetadata("bc", ToYaml(config), obs_mode, data, task_name, task_config_yaml);
}

BcPolicy::BcPolicy(const BcConfig& config, PolicyMetadata metadata)
    : ChunkedPolicy(config.n_obs, config.horizon, config.n_action_steps),
      config_(config),
      metadata_(std::move(metadata)) {
  metadata_.policy_kind = "bc";
  metadata_.policy_config_yaml = ToYaml(config_);
  if (metadata_.action_dim < 1) throw std::invalid_argument("BcPolicy: metadata.action_dim must be positive");
  Rng rng(config_.train.seed);
  encoder_ = MakeEncoder<float>(config_.encoder, metadata_.observation_mode, metadata_.obs_dims,
                                config_.n_obs, &rng);
  head_ =
      nn::MakeMlp<float>(encoder_->latent_dim(), config_.horizon * metadata_.action_dim, config_.head, &rng);
  normalizers_ = ObsNormalizers::Identity(metadata_.obs_dims);
}

void BcPolicy::set_normalizers(ObsNormalizers normalizers) {
  normalizers.CheckFits(metadata_.obs_dims, "BcPolicy::set_normalizers");
  normalizers_ = std::move(normalizers);
}

std::vector<nn::ParameterTensor> BcPolicy::parameter_tensors() const {
  std::vector<nn::ParameterTensor> out = nn::PrefixedTensors("encoder", encoder_->parameter_tensors(), 0);
  for (nn::ParameterTensor& t : nn::PrefixedTensors("head", head_.parameter_tensors(), encoder_->num_parameters())) {
    out.push_back(std::move(t));
  }
  return out;
}

nn::Vector<float> BcPolicy::GetParameters() const {
  return ConcatParameters({encoder_->parameters(), head_.parameters()});
}

void BcPolicy::SetParameters(const nn::Vector<float>& theta) {
  const ParameterSlices parts(theta, {encoder_->num_parameters(), head_.num_parameters()}, "BcPolicy::SetParameters");
  encoder_->mutable_parameters()->noalias() = parts[0];
  head_.mutable_parameters()->noalias() = parts[1];
}

const Eigen::MatrixXf& BcPolicy::Forward(const ObsBatch& obs, const nn::ForwardContext& ctx) {
  obs_ = obs;
  normalizers_.Apply(&obs_);
  encoder_->Encode(obs_, ctx, &z_, &enc_ws_);
  return head_.Forward(z_, &head_ws_, ctx);
}

double BcPolicy::Loss(const DemoBatch& batch, const nn::ForwardContext& ctx, nn::Vector<float>* grad) {
  const Eigen::MatrixXf& y = Forward(batch.obs, ctx);
  if (y.rows() != batch.actions.rows() || y.cols() != batch.actions.cols()) {
    throw std::invalid_argument("BcPolicy::Loss: the batch's action chunks are " +
                                std::to_string(batch.actions.rows()) + " x " +
                                std::to_string(batch.actions.cols()) + ", the head predicts " +
                                std::to_string(y.rows()) + " x " + std::to_string(y.cols()));
  }
  dy_ = y - batch.actions;
  const double n = static_cast<double>(dy_.size());
  const double loss = static_cast<double>(dy_.squaredNorm()) / n;
  if (grad == nullptr) return loss;
  const nn::Index ne = encoder_->num_parameters(), nh = head_.num_parameters();
  if (grad->size() != ne + nh) throw std::invalid_argument("BcPolicy::Loss: grad has the wrong size");
  dy_ *= static_cast<float>(2.0 / n);
  grad_head_.setZero(nh);
  grad_encoder_.setZero(ne);
  head_.Backward(dy_, &head_ws_, &dz_, &grad_head_);
  encoder_->Backward(dz_, &enc_ws_, &grad_encoder_);
  grad->head(ne) += grad_encoder_;
  grad->tail(nh) += grad_head_;
  return loss;
}

const Eigen::MatrixXf& BcPolicy::Predict(const ObsBatch& obs) { return Forward(obs, {}); }

Eigen::MatrixXf BcPolicy::PredictChunk(const std::deque<Observation>& history) {
  ObsBatch& window = chunk_obs_;
  window.Resize(metadata_.obs_dims, 1, n_obs());
  for (int f = 0; f < n_obs(); ++f) SetObsFrame(history[f], metadata_.obs_dims, 0, f, &window);
  const Eigen::MatrixXf& y = Predict(window);
  return Eigen::Map<const Eigen::MatrixXf>(y.data(), action_dim(), horizon());
}

TrainSummary BcPolicy::Train(const DemoDataset& data, const TrainOptions& options) {
  if (data.options().obs_mode != observation_mode() || !(data.dims() == metadata_.obs_dims) ||
      data.action_dim() != action_dim() || data.n_obs() != n_obs() || data.horizon() != horizon()) {
    throw std::invalid_argument("BcPolicy::Train: the dataset (mode " + data.options().obs_mode + ", n_obs " +
                                std::to_string(data.n_obs()) + ", horizon " + std::to_string(data.horizon()) +
                                ") does not fit the policy (mode " + observation_mode() + ", n_obs " +
                                std::to_string(n_obs()) + ", horizon " + std::to_string(horizon()) + ")");
  }
  set_normalizers(data.FitObsNormalizers(config_.obs_normalizer));
  return RunTraining(config_.train, data, this, options);
}

void BcPolicy::WriteCheckpoint(CheckpointWriter* w) const {
  WritePolicyMetadata(metadata_, w);
  w->WriteParameters("encoder", encoder_->parameter_tensors(), encoder_->parameters());
  w->WriteNetwork("head", head_);
  WriteObsNormalizers(normalizers_, action_dim(), w);
}

void BcPolicy::Save(const std::string& dir) const {
  SaveModelCheckpoint(*this, dir);
}

std::unique_ptr<BcPolicy> BcPolicy::Load(const std::string& dir) {
  const CheckpointReader r(CheckpointPath(dir));
  const PolicyMetadata m = ReadPolicyMetadataOfKind(r, "bc");
  const BcConfig config = ReadPolicyConfig<BcConfig>(r, m);
  auto policy = std::make_unique<BcPolicy>(config, m);
  nn::Vector<float> flat;
  r.ReadParameters("encoder", policy->encoder_->parameter_tensors(), &flat);
  policy->encoder_->set_parameters(flat);
  r.ReadNetwork("head", &policy->head_);
  policy->set_normalizers(ReadObsNormalizers(r, m.obs_dims));
  return policy;
}

std::unique_ptr<BcPolicy> TrainBc(const TrainRequest& request, TrainSummary* summary) {
  if (!request.base_dir.empty()) {
    throw ConfigError({"--base", 0, 0}, "bc trains from demonstrations alone and takes no base policy");
  }
  const std::string path = request.config_path.empty() ? DefaultPolicyConfigPath("bc") : request.config_path;
  BcConfig config = LoadYamlFile<BcConfig>(path, "bc");
  ApplyTrainOverrides(request, &config.train);
  const DemoDataset data(request.demos_path, BcDatasetOptions(config, request.obs_mode));
  if (!request.task_name.empty() && data.task() != request.task_name) {
    throw ConfigError({"--demos", 0, 0}, request.demos_path + " holds demonstrations of task '" +
                                             data.task() + "', not '" + request.task_name + "'");
  }
  auto policy = std::make_unique<BcPolicy>(
      config, MakeBcMetadata(config, request.obs_mode, data, request.task_name, request.task_config_yaml));
  TrainOptions options;
  options.label = "train bc";
  options.out_dir = request.out_dir;
  options.progress = request.progress;
  options.resolved_config_yaml = RunConfigYaml("bc", request, ToYaml(config));
  if (!request.out_dir.empty()) {
    MakeDirs(request.out_dir);
    WriteFileAtomic(request.out_dir + "/task.yaml", request.task_config_yaml);
  }
  const TrainSummary s = policy->Train(data, options);
  if (summary != nullptr) *summary = s;
  return policy;
}

}  // namespace difftop
