#include "baselines/residual.h"

#include <algorithm>
#include <filesystem>
#include <stdexcept>

#include "baselines/base_policy.h"
#include "core/errors.h"
#include "core/paths.h"
#include "core/yaml_io.h"

namespace difftop {
namespace {


int LastLinearLayer(const nn::Sequential<float>& net) {
  for (nn::Index i = net.num_layers(); i-- > 0;) {
    if (net.layer(i).type_name() == "Linear") return static_cast<int>(i);
  }
  throw std::logic_error("ResidualPolicy: the head has no Linear layer");
}

}  // namespace

DemoDatasetOptions ResidualDatasetOptions(const ResidualConfig& config, const std::string& obs_mode,
                                          const ChunkedPolicy& base) {
  DemoDatasetOptions o;
  o.obs_mode = obs_mode;
  o.cameras = config.encoder.cameras;
  o.n_obs = base.n_obs();
  o.horizon = base.horizon();
  o.val_fraction = config.train.val_fraction;
  o.split_seed = config.train.seed;
  return o;
}

PolicyMetadata MakeResidualMetadata(const ResidualConfig& config, const std::string& obs_mode,
                                    const DemoDataset& data, const std::vector<uint64_t>& base_train_seeds,
                                    const std::string& task_name, const std::string& task_config_yaml) {
  PolicyMetadata m = MakePolicyMetadata("residual", ToYaml(config), obs_mode, data, task_name, task_config_yaml);
  // The base's demonstration seeds too: evaluation must avoid both.
  const std::vector<uint64_t> own = m.train_seeds;
  for (uint64_t s : base_train_seeds) {
    if (std::find(own.begin(), own.end(), s) == own.end()) m.train_seeds.push_back(s);
  }
  return m;
}

ResidualPolicy::ResidualPolicy(const ResidualConfig& config, PolicyMetadata metadata,
                               std::unique_ptr<ChunkedPolicy> base, std::string base_dir)
    : ChunkedPolicy(base ? base->n_obs() : 1, base ? base->horizon() : 1, base ? base->n_action_steps() : 1),
      config_(config),
      metadata_(std::move(metadata)),
      base_(std::move(base)),
      base_dir_(std::move(base_dir)) {
  metadata_.policy_kind = "residual";
  metadata_.policy_config_yaml = ToYaml(config_);
  if (base_ == nullptr) throw std::invalid_argument("ResidualPolicy: needs a base policy");
  if (metadata_.action_dim < 1) {
    throw std::invalid_argument("ResidualPolicy: metadata.action_dim must be positive");
  }
  if (base_->observation_mode() != metadata_.observation_mode ||
      base_->action_dim() != metadata_.action_dim) {
    throw std::invalid_argument(
        "ResidualPolicy: the base (" + base_->kind() + ", " + base_->observation_mode() + ", action_dim " +
        std::to_string(base_->action_dim()) + ") does not fit the policy (" + metadata_.observation_mode +
        ", action_dim " + std::to_string(metadata_.action_dim) + ")");
  }
  Rng rng(config_.train.seed);
  encoder_ =
      MakeEncoder<float>(config_.encoder, metadata_.observation_mode, metadata_.obs_dims, n_obs(), &rng);
  const int chunk_rows = horizon() * metadata_.action_dim;
  head_ = nn::MakeMlp<float>(encoder_->latent_dim() + chunk_rows, chunk_rows, config_.head, &rng);
  head_.InitializeLayer(LastLinearLayer(head_), {nn::InitScheme::kZero, 0.0}, &rng);
  normalizers_ = ObsNormalizers::Identity(metadata_.obs_dims);
}

void ResidualPolicy::set_normalizers(ObsNormalizers normalizers) {
  normalizers.CheckFits(metadata_.obs_dims, "ResidualPolicy::set_normalizers");
  normalizers_ = std::move(normalizers);
}

std::vector<nn::ParameterTensor> ResidualPolicy::parameter_tensors() const {
  std::vector<nn::ParameterTensor> out = nn::PrefixedTensors("encoder", encoder_->parameter_tensors(), 0);
  for (nn::ParameterTensor& t : nn::PrefixedTensors("head", head_.parameter_tensors(), encoder_->num_parameters())) {
    out.push_back(std::move(t));
  }
  return out;
}

nn::Vector<float> ResidualPolicy::GetParameters() const {
  return ConcatParameters({encoder_->parameters(), head_.parameters()});
}

void ResidualPolicy::SetParameters(const nn::Vector<float>& theta) {
  const ParameterSlices parts(theta, {encoder_->num_parameters(), head_.num_parameters()}, "ResidualPolicy::SetParameters");
  encoder_->mutable_parameters()->noalias() = parts[0];
  head_.mutable_parameters()->noalias() = parts[1];
}

void ResidualPolicy::CacheBaseChunks(const DemoDataset& data) {
  if (data.n_obs() != n_obs() || data.horizon() != horizon() || !(data.dims() == metadata_.obs_dims)) {
    throw std::invalid_argument("ResidualPolicy::CacheBaseChunks: the dataset (n_obs " +
                                std::to_string(data.n_obs()) + ", horizon " + std::to_string(data.horizon()) +
                                ") does not fit the base (n_obs " + std::to_string(n_obs()) + ", horizon " +
                                std::to_string(horizon()) + "): use ResidualDatasetOptions");
  }
  base_cache_.Fill(base_.get(), data);
}

Eigen::Map<const Eigen::VectorXf> ResidualPolicy::cached_base_chunk(const SampleIndex& s) const {
  return base_cache_.chunk(s);
}

const Eigen::MatrixXf& ResidualPolicy::Forward(const ObsBatch& obs, const Eigen::MatrixXf& base_chunks,
                                               const nn::ForwardContext& ctx) {
  obs_ = obs;
  normalizers_.Apply(&obs_);
  encoder_->Encode(obs_, ctx, &z_, &enc_ws_);
  input_.resize(z_.rows() + base_chunks.rows(), z_.cols());
  input_.topRows(z_.rows()) = z_;
  input_.bottomRows(base_chunks.rows()) = base_chunks;
  return head_.Forward(input_, &head_ws_, ctx);
}

double ResidualPolicy::Loss(const DemoBatch& batch, const nn::ForwardContext& ctx, nn::Vector<float>* grad) {
  const int rows = horizon() * action_dim(), B = batch.size();
  if (batch.actions.rows() != rows || batch.actions.cols() != B) {
    throw std::invalid_argument("ResidualPolicy::Loss: the batch's action chunks are " +
                                std::to_string(batch.actions.rows()) + " x " +
                                std::to_string(batch.actions.cols()) + ", expected " + std::to_string(rows) +
                                " rows (the base's horizon * action_dim)");
  }
  base_batch_.resize(rows, B);
  for (int b = 0; b < B; ++b) base_batch_.col(b) = cached_base_chunk(batch.samples[b]);
  const Eigen::MatrixXf& delta = Forward(batch.obs, base_batch_, ctx);
  const float scale = static_cast<float>(config_.scale);
  dy_ = base_batch_ + scale * delta - batch.actions;
  const double n = static_cast<double>(dy_.size());
  const double loss = static_cast<double>(dy_.squaredNorm()) / n;
  if (grad == nullptr) return loss;
  const nn::Index ne = encoder_->num_parameters(), nh = head_.num_parameters();
  if (grad->size() != ne + nh) throw std::invalid_argument("ResidualPolicy::Loss: grad has the wrong size");
  dy_ *= static_cast<float>(2.0 / n) * scale;  // d loss / d delta
  grad_head_.setZero(nh);
  grad_encoder_.setZero(ne);
  head_.Backward(dy_, &head_ws_, &dinput_, &grad_head_);
  dz_ = dinput_.topRows(z_.rows());
  encoder_->Backward(dz_, &enc_ws_, &grad_encoder_);
  grad->head(ne) += grad_encoder_;
  grad->tail(nh) += grad_head_;
  return loss;
}

void ResidualPolicy::OnReset(uint64_t seed) { base_->Reset(seed); }

Eigen::MatrixXf ResidualPolicy::PredictChunk(const std::deque<Observation>& history) {
  const Eigen::MatrixXf base = base_->PredictChunkFrom(history).cwiseMax(-1.0f).cwiseMin(1.0f);
  chunk_obs_.Resize(metadata_.obs_dims, 1, n_obs());
  for (int f = 0; f < n_obs(); ++f) SetObsFrame(history[f], metadata_.obs_dims, 0, f, &chunk_obs_);
  base_batch_ = Eigen::Map<const Eigen::VectorXf>(base.data(), base.size());
  const Eigen::MatrixXf& delta = Forward(chunk_obs_, base_batch_, {});
  Eigen::MatrixXf chunk = base;
  Eigen::Map<Eigen::VectorXf>(chunk.data(), chunk.size()) += static_cast<float>(config_.scale) * delta.col(0);
  return chunk;
}

TrainSummary ResidualPolicy::Train(const DemoDataset& data, const TrainOptions& options) {
  if (data.options().obs_mode != observation_mode() || !(data.dims() == metadata_.obs_dims) ||
      data.action_dim() != action_dim() || data.n_obs() != n_obs() || data.horizon() != horizon()) {
    throw std::invalid_argument("ResidualPolicy::Train: the dataset (mode " + data.options().obs_mode +
                                ", n_obs " + std::to_string(data.n_obs()) + ", horizon " +
                                std::to_string(data.horizon()) + ") does not fit the policy (mode " +
                                observation_mode() + ", n_obs " + std::to_string(n_obs()) + ", horizon " +
                                std::to_string(horizon()) + ")");
  }
  CacheBaseChunks(data);
  set_normalizers(data.FitObsNormalizers(config_.obs_normalizer));
  if (!options.out_dir.empty()) SaveBaseBeside(*base_, base_dir_, options.out_dir);
  return RunTraining(config_.train, data, this, options);
}

void ResidualPolicy::WriteCheckpoint(CheckpointWriter* w) const {
  WritePolicyMetadata(metadata_, w);
  w->SetMetadata("base_kind", base_->kind());
  w->WriteParameters("encoder", encoder_->parameter_tensors(), encoder_->parameters());
  w->WriteNetwork("head", head_);
  WriteObsNormalizers(normalizers_, action_dim(), w);
}

void ResidualPolicy::Save(const std::string& dir) const {
  SaveBaseBeside(*base_, base_dir_, dir);
  SaveModelCheckpoint(*this, dir);
}

std::unique_ptr<ResidualPolicy> ResidualPolicy::Load(const std::string& dir) {
  const CheckpointReader r(CheckpointPath(dir));
  const PolicyMetadata m = ReadPolicyMetadataOfKind(r, "residual");
  const ResidualConfig config = ReadPolicyConfig<ResidualConfig>(r, m);
  const std::string base_dir = dir + "/base";
  auto policy = std::make_unique<ResidualPolicy>(config, m, LoadBasePolicy(base_dir), base_dir);
  nn::Vector<float> flat;
  r.ReadParameters("encoder", policy->encoder_->parameter_tensors(), &flat);
  policy->encoder_->set_parameters(flat);
  r.ReadNetwork("head", &policy->head_);
  policy->set_normalizers(ReadObsNormalizers(r, m.obs_dims));
  return policy;
}

std::unique_ptr<ResidualPolicy> TrainResidual(const TrainRequest& request, TrainSummary* summary) {
  if (request.base_dir.empty()) {
    std::string kinds;
    for (const std::string& k : BasePolicyKinds()) kinds += (kinds.empty() ? "" : ", ") + k;
    throw ConfigError({"--base", 0, 0},
                      "residual needs --base <checkpoint dir> of a trained base policy (" + kinds + ")");
  }
  const std::string path =
      request.config_path.empty() ? DefaultPolicyConfigPath("residual") : request.config_path;
  ResidualConfig config = LoadYamlFile<ResidualConfig>(path, "residual");
  ApplyTrainOverrides(request, &config.train);
  const PolicyMetadata base_meta = ReadPolicyMetadata(CheckpointReader(CheckpointPath(request.base_dir)));
  if (base_meta.observation_mode != request.obs_mode) {
    throw ConfigError({"--base", 0, 0}, request.base_dir + " holds a policy for observation mode '" +
                                            base_meta.observation_mode + "', not '" + request.obs_mode + "'");
  }
  if (!request.task_name.empty() && base_meta.task_name != request.task_name) {
    throw ConfigError({"--base", 0, 0}, request.base_dir + " holds a policy for task '" +
                                            base_meta.task_name + "', not '" + request.task_name + "'");
  }
  const std::string base_dir = StageBaseDir(request.base_dir, request.out_dir);
  std::unique_ptr<ChunkedPolicy> base = LoadBasePolicy(base_dir);
  const DemoDataset data(request.demos_path, ResidualDatasetOptions(config, request.obs_mode, *base));
  if (!request.task_name.empty() && data.task() != request.task_name) {
    throw ConfigError({"--demos", 0, 0}, request.demos_path + " holds demonstrations of task '" +
                                             data.task() + "', not '" + request.task_name + "'");
  }
  if (!(data.dims() == base_meta.obs_dims) || data.action_dim() != base_meta.action_dim) {
    throw ConfigError({"--base", 0, 0}, request.base_dir +
                                            " holds a policy for other observation sizes or "
                                            "action_dim than " +
                                            request.demos_path + " (" + std::to_string(base_meta.action_dim) +
                                            " vs " + std::to_string(data.action_dim()) + " actions)");
  }
  auto policy = std::make_unique<ResidualPolicy>(
      config,
      MakeResidualMetadata(config, request.obs_mode, data, base_meta.train_seeds, request.task_name,
                           request.task_config_yaml),
      std::move(base), base_dir);
  TrainOptions options;
  options.label = "train residual";
  options.out_dir = request.out_dir;
  options.progress = request.progress;
  options.resolved_config_yaml = RunConfigYaml("residual", request, ToYaml(config));
  if (!request.out_dir.empty()) WriteFileAtomic(request.out_dir + "/task.yaml", request.task_config_yaml);
  const TrainSummary s = policy->Train(data, options);
  if (summary != nullptr) *summary = s;
  return policy;
}

}  // namespace difftop
