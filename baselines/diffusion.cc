#include "baselines/diffusion.h"

#include <stdexcept>

#include "core/errors.h"
#include "core/paths.h"
#include "core/yaml_io.h"

namespace difftop {
namespace {

// The noise of a validation sample: a fixed function of (episode, step).
Rng ValidationRng(const SampleIndex& s) {
  return Rng(Mix64(HashString("diffusion.validation") ^
                   ((static_cast<uint64_t>(s.episode) << 32) | static_cast<uint32_t>(s.t))));
}

}  // namespace

TrainConfig DiffusionTrainDefaults() {
  TrainConfig t;
  t.steps = 20000;
  t.batch_size = 64;
  t.optimizer.kind = nn::OptimizerKind::kAdamW;
  t.optimizer.lr = 1e-3;
  t.optimizer.beta1 = 0.95;
  t.optimizer.beta2 = 0.999;
  t.optimizer.weight_decay = 1e-6;
  t.optimizer.schedule.kind = nn::LrScheduleKind::kCosine;
  t.optimizer.schedule.warmup_steps = 500;
  t.optimizer.schedule.total_steps = t.steps;
  t.use_ema = true;
  t.val_every = 2000;
  return t;
}

DemoDatasetOptions DiffusionDatasetOptions(const DiffusionConfig& config, const std::string& obs_mode) {
  DemoDatasetOptions o;
  o.obs_mode = obs_mode;
  o.cameras = config.encoder.cameras;
  o.n_obs = config.n_obs;
  o.horizon = config.horizon;
  o.val_fraction = config.train.val_fraction;
  o.split_seed = config.train.seed;
  return o;
}

PolicyMetadata MakeDiffusionMetadata(const DiffusionConfig& config, const std::string& obs_mode,
                                     const DemoDataset& data, const std::string& task_name,
                                     const std::string& task_config_yaml) {
  return MakePolicyMetadata("diffusion", ToYaml(config), obs_mode, data, task_name, task_config_yaml);
}

DiffusionPolicy::DiffusionPolicy(const DiffusionConfig& config, PolicyMetadata metadata)
    : ChunkedPolicy(config.n_obs, config.horizon, config.n_action_steps),
      config_(config),
      metadata_(std::move(metadata)),
      schedule_(config.noise) {
  metadata_.policy_kind = "diffusion";
  metadata_.policy_config_yaml = ToYaml(config_);
  if (metadata_.action_dim < 1) {
    throw std::invalid_argument("DiffusionPolicy: metadata.action_dim must be positive");
  }
  if (config_.num_inference_steps > config_.noise.num_train_timesteps) {
    throw std::invalid_argument("DiffusionPolicy: num_inference_steps exceeds noise.num_train_timesteps");
  }
  Rng rng(config_.train.seed);
  encoder_ = MakeEncoder<float>(config_.encoder, metadata_.observation_mode, metadata_.obs_dims,
                                config_.n_obs, &rng);
  denoiser_ = MakeDenoiser<float>(config_.denoiser, config_.horizon, metadata_.action_dim,
                                  encoder_->latent_dim(), &rng);
  normalizers_ = ObsNormalizers::Identity(metadata_.obs_dims);
}

void DiffusionPolicy::set_normalizers(ObsNormalizers normalizers) {
  normalizers.CheckFits(metadata_.obs_dims, "DiffusionPolicy::set_normalizers");
  normalizers_ = std::move(normalizers);
}

std::vector<nn::ParameterTensor> DiffusionPolicy::parameter_tensors() const {
  std::vector<nn::ParameterTensor> out = nn::PrefixedTensors("encoder", encoder_->parameter_tensors(), 0);
  for (nn::ParameterTensor& t :
       nn::PrefixedTensors("denoiser", denoiser_->parameter_tensors(), encoder_->num_parameters())) {
    out.push_back(std::move(t));
  }
  return out;
}

nn::Vector<float> DiffusionPolicy::GetParameters() const {
  return ConcatParameters({encoder_->parameters(), denoiser_->parameters()});
}

void DiffusionPolicy::SetParameters(const nn::Vector<float>& theta) {
  const ParameterSlices parts(theta, {encoder_->num_parameters(), denoiser_->num_parameters()},
                              "DiffusionPolicy::SetParameters");
  encoder_->mutable_parameters()->noalias() = parts[0];
  denoiser_->set_parameters(parts[1]);
}

void DiffusionPolicy::Encode(const ObsBatch& obs, const nn::ForwardContext& ctx) {
  obs_ = obs;
  normalizers_.Apply(&obs_);
  encoder_->Encode(obs_, ctx, &z_, &enc_ws_);
}

double DiffusionPolicy::Loss(const DemoBatch& batch, const nn::ForwardContext& ctx, nn::Vector<float>* grad) {
  const int batch_size = batch.size();
  const int rows = denoiser_->sample_dim();
  if (batch.actions.rows() != rows || batch.actions.cols() != batch_size) {
    throw std::invalid_argument("DiffusionPolicy::Loss: the batch's action chunks are " +
                                std::to_string(batch.actions.rows()) + " x " +
                                std::to_string(batch.actions.cols()) + ", the denoiser expects " +
                                std::to_string(rows) + " x " + std::to_string(batch_size));
  }
  Encode(batch.obs, ctx);
  timesteps_.resize(batch_size);
  eps_.resize(rows, batch_size);
  const int T = schedule_.num_train_timesteps();
  for (int b = 0; b < batch_size; ++b) {
    Rng sample_rng = ctx.rng == nullptr ? ValidationRng(batch.samples[b]) : Rng();
    Rng& r = ctx.rng == nullptr ? sample_rng : *ctx.rng;
    timesteps_[b] = static_cast<int>(r.UniformInt(static_cast<uint64_t>(T)));
    for (int i = 0; i < rows; ++i) eps_(i, b) = static_cast<float>(r.Normal());
  }
  schedule_.AddNoise(batch.actions, eps_, timesteps_, &xt_);
  const Eigen::MatrixXf& y = denoiser_->Forward(xt_, timesteps_, z_, &den_ws_);
  dy_ = y - schedule_.Target(batch.actions, eps_);
  const double n = static_cast<double>(dy_.size());
  const double loss = static_cast<double>(dy_.squaredNorm()) / n;
  if (grad == nullptr) return loss;
  const nn::Index ne = encoder_->num_parameters(), nd = denoiser_->num_parameters();
  if (grad->size() != ne + nd) throw std::invalid_argument("DiffusionPolicy::Loss: grad has the wrong size");
  dy_ *= static_cast<float>(2.0 / n);
  grad_denoiser_.setZero(nd);
  grad_encoder_.setZero(ne);
  denoiser_->Backward(dy_, &den_ws_, nullptr, &dz_, &grad_denoiser_);
  encoder_->Backward(dz_, &enc_ws_, &grad_encoder_);
  grad->head(ne) += grad_encoder_;
  grad->tail(nd) += grad_denoiser_;
  return loss;
}

Eigen::MatrixXf DiffusionPolicy::Sample(const ObsBatch& obs, Rng* rng, int num_inference_steps) {
  const int steps = num_inference_steps > 0 ? num_inference_steps : config_.num_inference_steps;
  Encode(obs, {});
  const int batch_size = obs.batch_size, rows = denoiser_->sample_dim();
  x_.resize(rows, batch_size);
  for (nn::Index i = 0; i < x_.size(); ++i) x_.data()[i] = static_cast<float>(rng->Normal());
  timesteps_.resize(batch_size);
  for (int t : schedule_.DdimTimesteps(steps)) {
    std::fill(timesteps_.begin(), timesteps_.end(), t);
    const Eigen::MatrixXf& out = denoiser_->Forward(x_, timesteps_, z_, &den_ws_);
    schedule_.DdimStep(t, steps, config_.eta, out, &x_, rng);
  }
  return x_;
}

Eigen::MatrixXf DiffusionPolicy::PredictChunk(const std::deque<Observation>& history) {
  ObsBatch& window = chunk_obs_;
  window.Resize(metadata_.obs_dims, 1, n_obs());
  for (int f = 0; f < n_obs(); ++f) SetObsFrame(history[f], metadata_.obs_dims, 0, f, &window);
  const Eigen::MatrixXf chunk = Sample(window, &rng_);
  return Eigen::Map<const Eigen::MatrixXf>(chunk.data(), action_dim(), horizon());
}

TrainSummary DiffusionPolicy::Train(const DemoDataset& data, const TrainOptions& options) {
  if (data.options().obs_mode != observation_mode() || !(data.dims() == metadata_.obs_dims) ||
      data.action_dim() != action_dim() || data.n_obs() != n_obs() || data.horizon() != horizon()) {
    throw std::invalid_argument("DiffusionPolicy::Train: the dataset (mode " + data.options().obs_mode +
                                ", n_obs " + std::to_string(data.n_obs()) + ", horizon " +
                                std::to_string(data.horizon()) + ") does not fit the policy (mode " +
                                observation_mode() + ", n_obs " + std::to_string(n_obs()) + ", horizon " +
                                std::to_string(horizon()) + ")");
  }
  set_normalizers(data.FitObsNormalizers(config_.obs_normalizer));
  return RunTraining(config_.train, data, this, options);
}

void DiffusionPolicy::WriteCheckpoint(CheckpointWriter* w) const {
  WritePolicyMetadata(metadata_, w);
  w->WriteParameters("encoder", encoder_->parameter_tensors(), encoder_->parameters());
  w->WriteParameters("denoiser", denoiser_->parameter_tensors(), denoiser_->parameters());
  WriteObsNormalizers(normalizers_, action_dim(), w);
}

void DiffusionPolicy::Save(const std::string& dir) const {
  SaveModelCheckpoint(*this, dir);
}

std::unique_ptr<DiffusionPolicy> DiffusionPolicy::Load(const std::string& dir) {
  const CheckpointReader r(CheckpointPath(dir));
  const PolicyMetadata m = ReadPolicyMetadataOfKind(r, "diffusion");
  const DiffusionConfig config = ReadPolicyConfig<DiffusionConfig>(r, m);
  auto policy = std::make_unique<DiffusionPolicy>(config, m);
  nn::Vector<float> flat;
  r.ReadParameters("encoder", policy->encoder_->parameter_tensors(), &flat);
  policy->encoder_->set_parameters(flat);
  r.ReadParameters("denoiser", policy->denoiser_->parameter_tensors(), &flat);
  policy->denoiser_->set_parameters(flat);
  policy->set_normalizers(ReadObsNormalizers(r, m.obs_dims));
  return policy;
}

std::unique_ptr<DiffusionPolicy> TrainDiffusion(const TrainRequest& request, TrainSummary* summary) {
  if (!request.base_dir.empty()) {
    throw ConfigError({"--base", 0, 0},
                      "diffusion trains from demonstrations alone and takes no base policy");
  }
  const std::string path =
      request.config_path.empty() ? DefaultPolicyConfigPath("diffusion") : request.config_path;
  DiffusionConfig config = LoadYamlFile<DiffusionConfig>(path, "diffusion");
  ApplyTrainOverrides(request, &config.train);
  const DemoDataset data(request.demos_path, DiffusionDatasetOptions(config, request.obs_mode));
  if (!request.task_name.empty() && data.task() != request.task_name) {
    throw ConfigError({"--demos", 0, 0}, request.demos_path + " holds demonstrations of task '" +
                                             data.task() + "', not '" + request.task_name + "'");
  }
  auto policy = std::make_unique<DiffusionPolicy>(
      config,
      MakeDiffusionMetadata(config, request.obs_mode, data, request.task_name, request.task_config_yaml));
  TrainOptions options;
  options.label = "train diffusion";
  options.out_dir = request.out_dir;
  options.progress = request.progress;
  options.resolved_config_yaml = RunConfigYaml("diffusion", request, ToYaml(config));
  if (!request.out_dir.empty()) {
    MakeDirs(request.out_dir);
    WriteFileAtomic(request.out_dir + "/task.yaml", request.task_config_yaml);
  }
  const TrainSummary s = policy->Train(data, options);
  if (summary != nullptr) *summary = s;
  return policy;
}

}  // namespace difftop
