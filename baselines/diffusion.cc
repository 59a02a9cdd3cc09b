#include "baselines/diffusion.h"

#include <stdexcept>

#include "core/errors.h"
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
  t.optimizer.lr = 3e-3;  // chosen on validation seeds (tasks/suites/tune_diffusion_lr.yaml)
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

DemoDatasetOptions DiffusionPolicy::DatasetOptions(const DiffusionConfig& config, const std::string& obs_mode,
                                                   const ChunkedPolicy* /*base*/) {
  DemoDatasetOptions o;
  o.obs_mode = obs_mode;
  o.cameras = config.encoder.cameras;
  o.n_obs = config.n_obs;
  o.horizon = config.horizon;
  o.val_fraction = config.train.val_fraction;
  o.split_seed = config.train.seed;
  return o;
}

DiffusionPolicy::DiffusionPolicy(const DiffusionConfig& config, PolicyMetadata metadata, BasePolicy base)
    : LearnedPolicy({kKind, ToYaml(config), DatasetOptions(config, metadata.observation_mode), config.n_obs,
                     config.horizon, config.n_action_steps, config.train,
                     config.obs_normalizer},
                    std::move(metadata), std::move(base)),
      config_(config),
      schedule_(config.noise) {
  CheckValid(config_, "DiffusionPolicy");
  Rng rng(config_.train.seed);
  encoder_ = MakeEncoder<float>(config_.encoder, observation_mode(), this->metadata().obs_dims, config_.n_obs, &rng);
  denoiser_ = MakeDenoiser<float>(config_.denoiser, config_.horizon, action_dim(), encoder_->latent_dim(), &rng);
  AddParameterGroup("encoder", encoder_.get());
  AddParameterGroup("denoiser", denoiser_.get());
}

void DiffusionPolicy::Encode(const ObsBatch& obs, const nn::ForwardContext& ctx) {
  obs_ = obs;
  normalizers().Apply(&obs_);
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
  window.Resize(metadata().obs_dims, 1, n_obs());
  for (int f = 0; f < n_obs(); ++f) SetObsFrame(history[f], metadata().obs_dims, 0, f, &window);
  const Eigen::MatrixXf chunk = Sample(window, &rng_);
  return Eigen::Map<const Eigen::MatrixXf>(chunk.data(), action_dim(), horizon());
}

}  // namespace difftop
