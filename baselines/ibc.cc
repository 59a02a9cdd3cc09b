#include "baselines/ibc.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <stdexcept>

#include "baselines/base_policy.h"
#include "core/errors.h"
#include "core/paths.h"
#include "core/yaml_io.h"

namespace difftop {
namespace {

// The counter-examples of a validation sample: a fixed function of (episode, step).
Rng ValidationRng(const SampleIndex& s) {
  return Rng(Mix64(HashString("ibc.validation") ^
                   ((static_cast<uint64_t>(s.episode) << 32) | static_cast<uint32_t>(s.t))));
}

// Index of the lowest energy (the first one on ties).
Eigen::Index ArgMin(const Eigen::MatrixXf& energies) {
  Eigen::Index best = 0;
  for (Eigen::Index n = 1; n < energies.cols(); ++n) {
    if (energies(0, n) < energies(0, best)) best = n;
  }
  return best;
}

}  // namespace

TrainConfig IbcTrainDefaults() {
  TrainConfig t;
  t.steps = 2000;
  t.batch_size = 32;
  t.optimizer.kind = nn::OptimizerKind::kAdamW;
  t.optimizer.lr = 1e-3;
  t.optimizer.weight_decay = 1e-6;
  t.optimizer.schedule.kind = nn::LrScheduleKind::kCosine;
  t.optimizer.schedule.warmup_steps = 100;
  t.optimizer.schedule.total_steps = t.steps;
  t.use_ema = false;
  t.val_every = 500;
  return t;
}

DemoDatasetOptions IbcDatasetOptions(const IbcConfig& config, const std::string& obs_mode) {
  DemoDatasetOptions o;
  o.obs_mode = obs_mode;
  o.cameras = config.encoder.cameras;
  o.n_obs = config.n_obs;
  o.horizon = config.horizon;
  o.val_fraction = config.train.val_fraction;
  o.split_seed = config.train.seed;
  return o;
}

PolicyMetadata MakeIbcMetadata(const IbcConfig& config, const std::string& obs_mode, const DemoDataset& data,
                               const std::string& task_name, const std::string& task_config_yaml) {
  return MakePolicyMetadata("ibc", ToYaml(config), obs_mode, data, task_name, task_config_yaml);
}

IbcPolicy::IbcPolicy(const IbcConfig& config, PolicyMetadata metadata, std::unique_ptr<ChunkedPolicy> base,
                     std::string base_dir)
    : ChunkedPolicy(config.n_obs, config.horizon, config.n_action_steps),
      config_(config),
      metadata_(std::move(metadata)),
      base_(std::move(base)),
      base_dir_(std::move(base_dir)) {
  metadata_.policy_kind = "ibc";
  metadata_.policy_config_yaml = ToYaml(config_);
  if (metadata_.action_dim < 1)
    throw std::invalid_argument("IbcPolicy: metadata.action_dim must be positive");
  if (config_.seed_from_base != (base_ != nullptr)) {
    throw std::invalid_argument(config_.seed_from_base ? "IbcPolicy: seed_from_base needs a base policy"
                                                       : "IbcPolicy: a base policy needs seed_from_base");
  }
  if (base_ != nullptr &&
      (base_->observation_mode() != metadata_.observation_mode ||
       base_->action_dim() != metadata_.action_dim || base_->horizon() < config_.horizon)) {
    throw std::invalid_argument(
        "IbcPolicy: the base policy (" + base_->kind() + ", mode " + base_->observation_mode() +
        ", action_dim " + std::to_string(base_->action_dim()) + ", horizon " +
        std::to_string(base_->horizon()) + ") does not fit (mode " + metadata_.observation_mode +
        ", action_dim " + std::to_string(metadata_.action_dim) + ", horizon at least " +
        std::to_string(config_.horizon) + ")");
  }
  Rng rng(config_.train.seed);
  encoder_ = MakeEncoder<float>(config_.encoder, metadata_.observation_mode, metadata_.obs_dims,
                                config_.n_obs, &rng);
  energy_ = nn::MakeMlp<float>(encoder_->latent_dim() + config_.horizon * metadata_.action_dim, 1,
                               config_.energy, &rng);
  normalizers_ = ObsNormalizers::Identity(metadata_.obs_dims);
}

void IbcPolicy::set_normalizers(ObsNormalizers normalizers) {
  normalizers.CheckFits(metadata_.obs_dims, "IbcPolicy::set_normalizers");
  normalizers_ = std::move(normalizers);
}

std::vector<nn::ParameterTensor> IbcPolicy::parameter_tensors() const {
  std::vector<nn::ParameterTensor> out = nn::PrefixedTensors("encoder", encoder_->parameter_tensors(), 0);
  for (nn::ParameterTensor& t : nn::PrefixedTensors("energy", energy_.parameter_tensors(), encoder_->num_parameters())) {
    out.push_back(std::move(t));
  }
  return out;
}

nn::Vector<float> IbcPolicy::GetParameters() const {
  return ConcatParameters({encoder_->parameters(), energy_.parameters()});
}

void IbcPolicy::SetParameters(const nn::Vector<float>& theta) {
  const ParameterSlices parts(theta, {encoder_->num_parameters(), energy_.num_parameters()}, "IbcPolicy::SetParameters");
  encoder_->mutable_parameters()->noalias() = parts[0];
  energy_.mutable_parameters()->noalias() = parts[1];
}

void IbcPolicy::Encode(const ObsBatch& obs, const nn::ForwardContext& ctx) {
  obs_ = obs;
  normalizers_.Apply(&obs_);
  encoder_->Encode(obs_, ctx, &z_, &enc_ws_);
}

double IbcPolicy::Loss(const DemoBatch& batch, const nn::ForwardContext& ctx, nn::Vector<float>* grad) {
  const int batch_size = batch.size();
  const int rows = config_.horizon * action_dim(), latent = encoder_->latent_dim();
  if (batch.actions.rows() != rows || batch.actions.cols() != batch_size) {
    throw std::invalid_argument("IbcPolicy::Loss: the batch's action chunks are " +
                                std::to_string(batch.actions.rows()) + " x " +
                                std::to_string(batch.actions.cols()) + ", the energy expects " +
                                std::to_string(rows) + " x " + std::to_string(batch_size));
  }
  Encode(batch.obs, ctx);
  const int k = config_.num_counter_examples, m = k + 1;
  // Column b m + j: sample b with its positive (j = 0) or counter-example j.
  input_.resize(latent + rows, static_cast<nn::Index>(batch_size) * m);
  for (int b = 0; b < batch_size; ++b) {
    Rng sample_rng = ctx.rng == nullptr ? ValidationRng(batch.samples[b]) : Rng();
    Rng& r = ctx.rng == nullptr ? sample_rng : *ctx.rng;
    for (int j = 0; j < m; ++j) {
      const nn::Index c = static_cast<nn::Index>(b) * m + j;
      input_.col(c).head(latent) = z_.col(b);
      if (j == 0) {
        input_.col(c).tail(rows) = batch.actions.col(b);
      } else {
        for (int i = 0; i < rows; ++i) input_(latent + i, c) = static_cast<float>(r.Uniform(-1.0, 1.0));
      }
    }
  }
  const Eigen::MatrixXf& e = energy_.Forward(input_, &energy_ws_, ctx);
  const double inv_t = 1.0 / config_.temperature;
  dy_.resize(1, e.cols());
  double loss = 0.0;
  for (int b = 0; b < batch_size; ++b) {
    const nn::Index c0 = static_cast<nn::Index>(b) * m;
    double max_logit = -e(0, c0) * inv_t;
    for (int j = 1; j < m; ++j) max_logit = std::max(max_logit, -e(0, c0 + j) * inv_t);
    double sum = 0.0;
    for (int j = 0; j < m; ++j) sum += std::exp(-e(0, c0 + j) * inv_t - max_logit);
    loss += max_logit + std::log(sum) + e(0, c0) * inv_t;
    // dL_b/dE_j = -(p_j - [j = 0]) / temperature, averaged over the batch.
    for (int j = 0; j < m; ++j) {
      const double p = std::exp(-e(0, c0 + j) * inv_t - max_logit) / sum;
      dy_(0, c0 + j) = static_cast<float>(-(p - (j == 0 ? 1.0 : 0.0)) * inv_t / batch_size);
    }
  }
  loss /= batch_size;
  if (grad == nullptr) return loss;
  const nn::Index ne = encoder_->num_parameters(), nh = energy_.num_parameters();
  if (grad->size() != ne + nh) throw std::invalid_argument("IbcPolicy::Loss: grad has the wrong size");
  grad_energy_.setZero(nh);
  grad_encoder_.setZero(ne);
  energy_.Backward(dy_, &energy_ws_, &dinput_, &grad_energy_);
  dz_.setZero(latent, batch_size);
  for (int b = 0; b < batch_size; ++b) {
    dz_.col(b) = dinput_.block(0, static_cast<nn::Index>(b) * m, latent, m).rowwise().sum();
  }
  encoder_->Backward(dz_, &enc_ws_, &grad_encoder_);
  grad->head(ne) += grad_encoder_;
  grad->tail(nh) += grad_energy_;
  return loss;
}

const Eigen::MatrixXf& IbcPolicy::CandidateEnergies(const Eigen::MatrixXf& actions) {
  const int latent = encoder_->latent_dim();
  input_.resize(latent + actions.rows(), actions.cols());
  input_.topRows(latent) = z_.col(0).replicate(1, actions.cols());
  input_.bottomRows(actions.rows()) = actions;
  return energy_.Forward(input_, &energy_ws_);
}

Eigen::VectorXf IbcPolicy::Energies(const ObsBatch& obs, const Eigen::MatrixXf& actions) {
  if (obs.batch_size != 1 || actions.rows() != config_.horizon * action_dim()) {
    throw std::invalid_argument("IbcPolicy::Energies: needs one window and (H na) rows");
  }
  Encode(obs, {});
  return CandidateEnergies(actions).row(0).transpose();
}

Eigen::MatrixXf IbcPolicy::ActionGradients(const ObsBatch& obs, const Eigen::MatrixXf& actions) {
  if (obs.batch_size != 1 || actions.rows() != config_.horizon * action_dim()) {
    throw std::invalid_argument("IbcPolicy::ActionGradients: needs one window and (H na) rows");
  }
  Encode(obs, {});
  CandidateEnergies(actions);
  energy_.Backward(Eigen::MatrixXf::Ones(1, actions.cols()), &energy_ws_, &dinput_, nullptr);
  return dinput_.bottomRows(actions.rows());
}

Eigen::MatrixXf IbcPolicy::InitialPopulation(int n, Rng* rng, const Eigen::VectorXf* center) const {
  const int rows = config_.horizon * action_dim();
  Eigen::MatrixXf pop(rows, n);
  for (int c = 0; c < n; ++c) {
    for (int i = 0; i < rows; ++i) {
      pop(i, c) =
          center == nullptr
              ? static_cast<float>(rng->Uniform(-1.0, 1.0))
              : std::clamp(static_cast<float>((*center)(i) + config_.base_noise_scale * rng->Normal()), -1.0f,
                           1.0f);
    }
  }
  return pop;
}

Eigen::VectorXf IbcPolicy::Dfo(Rng* rng, const Eigen::VectorXf* center) {
  const IbcDfoConfig& d = config_.dfo;
  Eigen::MatrixXf pop = InitialPopulation(d.samples, rng, center), next(pop.rows(), pop.cols());
  std::vector<double> cdf(d.samples);
  double sigma = d.noise_scale;
  const double inv_t = 1.0 / config_.temperature;
  for (int it = 0; it < d.iterations; ++it) {
    const Eigen::MatrixXf& e = CandidateEnergies(pop);
    const double max_logit = -static_cast<double>(e.minCoeff()) * inv_t;
    double sum = 0.0;
    for (int n = 0; n < d.samples; ++n) {
      sum += std::exp(-e(0, n) * inv_t - max_logit);
      cdf[n] = sum;
    }
    for (int n = 0; n < d.samples; ++n) {
      const double u = rng->Uniform() * sum;
      const auto pick = std::upper_bound(cdf.begin(), cdf.end(), u) - cdf.begin();
      const nn::Index src = std::min<nn::Index>(pick, d.samples - 1);
      for (nn::Index i = 0; i < pop.rows(); ++i) {
        next(i, n) = std::clamp(static_cast<float>(pop(i, src) + sigma * rng->Normal()), -1.0f, 1.0f);
      }
    }
    pop.swap(next);
    sigma *= d.noise_shrink;
  }
  return pop.col(ArgMin(CandidateEnergies(pop)));
}

Eigen::VectorXf IbcPolicy::Langevin(Rng* rng, const Eigen::VectorXf* center) {
  const IbcLangevinConfig& l = config_.langevin;
  Eigen::MatrixXf pop = InitialPopulation(l.samples, rng, center);
  const Eigen::MatrixXf ones = Eigen::MatrixXf::Ones(1, l.samples);
  const int rows = static_cast<int>(pop.rows());
  for (int it = 0; it < l.iterations; ++it) {
    const double frac = 1.0 - static_cast<double>(it) / l.iterations;
    const double step =
        (l.step_size_init - l.step_size_final) * std::pow(frac, l.step_size_power) + l.step_size_final;
    CandidateEnergies(pop);
    energy_.Backward(ones, &energy_ws_, &dinput_, nullptr);
    for (int c = 0; c < l.samples; ++c) {
      for (int i = 0; i < rows; ++i) {
        const double delta =
            std::clamp(step * (0.5 * dinput_(input_.rows() - rows + i, c) + l.noise_scale * rng->Normal()),
                       -l.delta_clip, l.delta_clip);
        pop(i, c) = std::clamp(static_cast<float>(pop(i, c) - delta), -1.0f, 1.0f);
      }
    }
  }
  return pop.col(ArgMin(CandidateEnergies(pop)));
}

Eigen::VectorXf IbcPolicy::Optimize(const ObsBatch& obs, Rng* rng, const Eigen::VectorXf* center) {
  if (obs.batch_size != 1) throw std::invalid_argument("IbcPolicy::Optimize: needs one window");
  if (center != nullptr && center->size() != config_.horizon * action_dim()) {
    throw std::invalid_argument("IbcPolicy::Optimize: the centre has the wrong size");
  }
  Encode(obs, {});
  return config_.inference == "langevin" ? Langevin(rng, center) : Dfo(rng, center);
}

Eigen::MatrixXf IbcPolicy::PredictChunk(const std::deque<Observation>& history) {
  ObsBatch& window = chunk_obs_;
  window.Resize(metadata_.obs_dims, 1, n_obs());
  for (int f = 0; f < n_obs(); ++f) SetObsFrame(history[f], metadata_.obs_dims, 0, f, &window);
  Eigen::VectorXf center;
  if (base_ != nullptr) {
    const Eigen::MatrixXf base_chunk = base_->PredictChunkFrom(history);
    center = Eigen::Map<const Eigen::VectorXf>(base_chunk.data(), config_.horizon * action_dim());
  }
  const Eigen::VectorXf chunk = Optimize(window, &rng_, base_ != nullptr ? &center : nullptr);
  return Eigen::Map<const Eigen::MatrixXf>(chunk.data(), action_dim(), horizon());
}

void IbcPolicy::OnReset(uint64_t seed) {
  rng_ = Rng(seed);
  if (base_ != nullptr) base_->Reset(seed);
}

TrainSummary IbcPolicy::Train(const DemoDataset& data, const TrainOptions& options) {
  if (data.options().obs_mode != observation_mode() || !(data.dims() == metadata_.obs_dims) ||
      data.action_dim() != action_dim() || data.n_obs() != n_obs() || data.horizon() != horizon()) {
    throw std::invalid_argument("IbcPolicy::Train: the dataset (mode " + data.options().obs_mode +
                                ", n_obs " + std::to_string(data.n_obs()) + ", horizon " +
                                std::to_string(data.horizon()) + ") does not fit the policy (mode " +
                                observation_mode() + ", n_obs " + std::to_string(n_obs()) + ", horizon " +
                                std::to_string(horizon()) + ")");
  }
  set_normalizers(data.FitObsNormalizers(config_.obs_normalizer));
  if (base_ != nullptr && !options.out_dir.empty()) SaveBaseBeside(*base_, base_dir_, options.out_dir);
  return RunTraining(config_.train, data, this, options);
}

void IbcPolicy::WriteCheckpoint(CheckpointWriter* w) const {
  WritePolicyMetadata(metadata_, w);
  w->WriteParameters("encoder", encoder_->parameter_tensors(), encoder_->parameters());
  w->WriteNetwork("energy", energy_);
  WriteObsNormalizers(normalizers_, action_dim(), w);
}

void IbcPolicy::Save(const std::string& dir) const {
  if (base_ != nullptr) SaveBaseBeside(*base_, base_dir_, dir);
  SaveModelCheckpoint(*this, dir);
}

std::unique_ptr<IbcPolicy> IbcPolicy::Load(const std::string& dir) {
  const CheckpointReader r(CheckpointPath(dir));
  const PolicyMetadata m = ReadPolicyMetadataOfKind(r, "ibc");
  const IbcConfig config = ReadPolicyConfig<IbcConfig>(r, m);
  std::unique_ptr<ChunkedPolicy> base;
  if (config.seed_from_base) base = LoadBasePolicy(dir + "/base");
  auto policy = std::make_unique<IbcPolicy>(config, m, std::move(base), config.seed_from_base ? dir + "/base" : "");
  nn::Vector<float> flat;
  r.ReadParameters("encoder", policy->encoder_->parameter_tensors(), &flat);
  policy->encoder_->set_parameters(flat);
  r.ReadNetwork("energy", &policy->energy_);
  policy->set_normalizers(ReadObsNormalizers(r, m.obs_dims));
  return policy;
}

std::unique_ptr<IbcPolicy> TrainIbc(const TrainRequest& request, TrainSummary* summary) {
  const std::string path = request.config_path.empty() ? DefaultPolicyConfigPath("ibc") : request.config_path;
  IbcConfig config = LoadYamlFile<IbcConfig>(path, "ibc");
  if (!config.seed_from_base && !request.base_dir.empty()) {
    throw ConfigError({"--base", 0, 0},
                      "ibc takes a base policy only with seed_from_base: true (e.g. --config "
                      "baselines/configs/ibc_diffusion.yaml)");
  }
  if (config.seed_from_base && (request.base_dir.empty() || request.out_dir.empty())) {
    throw ConfigError({path, 0, 0},
                      "seed_from_base: true needs a base policy (--base <checkpoint dir>) and an "
                      "output directory");
  }
  ApplyTrainOverrides(request, &config.train);
  const DemoDataset data(request.demos_path, IbcDatasetOptions(config, request.obs_mode));
  if (!request.task_name.empty() && data.task() != request.task_name) {
    throw ConfigError({"--demos", 0, 0}, request.demos_path + " holds demonstrations of task '" +
                                             data.task() + "', not '" + request.task_name + "'");
  }
  std::unique_ptr<ChunkedPolicy> base;
  std::string base_dir;
  if (config.seed_from_base) {
    base_dir = StageBaseDir(request.base_dir, request.out_dir);
    base = LoadBasePolicy(base_dir);
    if (base->observation_mode() != request.obs_mode || base->horizon() < config.horizon) {
      throw ConfigError({"--base", 0, 0}, request.base_dir + " holds a '" + base->kind() +
                                              "' policy of mode '" + base->observation_mode() +
                                              "' and horizon " + std::to_string(base->horizon()) +
                                              "; ibc needs mode '" + request.obs_mode +
                                              "' and horizon at least " + std::to_string(config.horizon));
    }
  }
  auto policy = std::make_unique<IbcPolicy>(
      config, MakeIbcMetadata(config, request.obs_mode, data, request.task_name, request.task_config_yaml),
      std::move(base), base_dir);
  TrainOptions options;
  options.label = "train ibc";
  options.out_dir = request.out_dir;
  options.progress = request.progress;
  options.resolved_config_yaml = RunConfigYaml("ibc", request, ToYaml(config));
  if (!request.out_dir.empty()) {
    MakeDirs(request.out_dir);
    WriteFileAtomic(request.out_dir + "/task.yaml", request.task_config_yaml);
  }
  const TrainSummary s = policy->Train(data, options);
  if (summary != nullptr) *summary = s;
  return policy;
}

}  // namespace difftop
