#include "baselines/ibc.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <stdexcept>

#include "learning/base_policy.h"
#include "core/errors.h"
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

DemoDatasetOptions IbcPolicy::DatasetOptions(const IbcConfig& config, const std::string& obs_mode,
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

std::string IbcPolicy::AdoptBase(IbcConfig* config) {
  config->seed_from_base = true;  // `train --base D`: IBC+X, the population centred on D's chunk
  return "";
}

std::string IbcPolicy::BaseMismatch(const IbcConfig& config, const ChunkedPolicy& base) {
  if (base.horizon() >= config.horizon) return "";
  return "holds a '" + base.kind() + "' policy of horizon " + std::to_string(base.horizon()) +
         "; ibc needs a base of horizon at least " + std::to_string(config.horizon);
}

IbcPolicy::IbcPolicy(const IbcConfig& config, PolicyMetadata metadata, BasePolicy base)
    : LearnedPolicy({kKind, ToYaml(config), DatasetOptions(config, metadata.observation_mode), config.n_obs,
                     config.horizon, config.n_action_steps, config.train,
                     config.obs_normalizer},
                    std::move(metadata), std::move(base)),
      config_(config) {
  CheckValid(config_, "IbcPolicy");
  if (config_.seed_from_base != (this->base() != nullptr)) {
    throw std::invalid_argument(config_.seed_from_base ? "IbcPolicy: seed_from_base needs a base policy"
                                                       : "IbcPolicy: a base policy needs seed_from_base");
  }
  if (this->base() != nullptr && !BaseMismatch(config_, *this->base()).empty()) {
    throw std::invalid_argument("IbcPolicy: the base policy " + BaseMismatch(config_, *this->base()));
  }
  Rng rng(config_.train.seed);
  encoder_ = MakeEncoder<float>(config_.encoder, observation_mode(), this->metadata().obs_dims, config_.n_obs, &rng);
  energy_ = nn::MakeMlp<float>(encoder_->latent_dim() + config_.horizon * action_dim(), 1, config_.energy, &rng);
  AddParameterGroup("encoder", encoder_.get());
  AddParameterGroup("energy", &energy_);
}

void IbcPolicy::Encode(const ObsBatch& obs, const nn::ForwardContext& ctx) {
  obs_ = obs;
  normalizers().Apply(&obs_);
  encoder_->Encode(obs_, ctx, &z_, &enc_ws_);
}

double IbcPolicy::Loss(const DemoBatch& batch, const nn::ForwardContext& ctx, nn::Vector<float>* grad) {
  const int batch_size = batch.size();
  const int rows = config_.horizon * action_dim();
  if (batch.actions.rows() != rows || batch.actions.cols() != batch_size) {
    throw std::invalid_argument("IbcPolicy::Loss: the batch's action chunks are " +
                                std::to_string(batch.actions.rows()) + " x " +
                                std::to_string(batch.actions.cols()) + ", the energy expects " +
                                std::to_string(rows) + " x " + std::to_string(batch_size));
  }
  Encode(batch.obs, ctx);
  const int k = config_.num_counter_examples, m = k + 1;
  // Column b m + j: sample b's positive (j = 0) or counter-example j. The energy's input is [z_b; chunk]; its
  // first layer takes z_b's product once per sample (ForwardShared), so input_ holds only the chunks.
  input_.resize(rows, static_cast<nn::Index>(batch_size) * m);
  for (int b = 0; b < batch_size; ++b) {
    Rng sample_rng = ctx.rng == nullptr ? ValidationRng(batch.samples[b]) : Rng();
    Rng& r = ctx.rng == nullptr ? sample_rng : *ctx.rng;
    const nn::Index c0 = static_cast<nn::Index>(b) * m;
    input_.col(c0) = batch.actions.col(b);
    for (int j = 1; j < m; ++j) {
      for (int i = 0; i < rows; ++i) input_(i, c0 + j) = static_cast<float>(r.Uniform(-1.0, 1.0));
    }
  }
  const Eigen::MatrixXf& e = energy_.ForwardShared(z_, input_, m, &energy_ws_, ctx);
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
  // dz_b: the sum over sample b's m columns of dE/dz (BackwardShared's shared-row gradient); the chunks'
  // gradients are not needed.
  energy_.BackwardShared(dy_, &energy_ws_, &dz_, nullptr, &grad_energy_);
  encoder_->Backward(dz_, &enc_ws_, &grad_encoder_);
  grad->head(ne) += grad_encoder_;
  grad->tail(nh) += grad_energy_;
  return loss;
}

const Eigen::MatrixXf& IbcPolicy::CandidateEnergies(const Eigen::MatrixXf& actions) {
  // One group of actions.cols() candidates sharing z_.col(0) (ForwardShared).
  return energy_.ForwardShared(z_.col(0), actions, actions.cols(), &energy_ws_);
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
  energy_.BackwardShared(Eigen::MatrixXf::Ones(1, actions.cols()), &energy_ws_, nullptr, &dinput_, nullptr);
  return dinput_;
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
    energy_.BackwardShared(ones, &energy_ws_, nullptr, &dinput_, nullptr);
    for (int c = 0; c < l.samples; ++c) {
      for (int i = 0; i < rows; ++i) {
        const double delta =
            std::clamp(step * (0.5 * dinput_(i, c) + l.noise_scale * rng->Normal()),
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
  return config_.inference == IbcInference::kLangevin ? Langevin(rng, center) : Dfo(rng, center);
}

Eigen::MatrixXf IbcPolicy::PredictChunk(const std::deque<Observation>& history) {
  ObsBatch& window = chunk_obs_;
  window.Resize(metadata().obs_dims, 1, n_obs());
  for (int f = 0; f < n_obs(); ++f) SetObsFrame(history[f], metadata().obs_dims, 0, f, &window);
  Eigen::VectorXf center;
  if (base() != nullptr) {
    const Eigen::MatrixXf base_chunk = mutable_base()->PredictChunkFrom(history);
    center = Eigen::Map<const Eigen::VectorXf>(base_chunk.data(), config_.horizon * action_dim());
  }
  const Eigen::VectorXf chunk = Optimize(window, &rng_, base() != nullptr ? &center : nullptr);
  return Eigen::Map<const Eigen::MatrixXf>(chunk.data(), action_dim(), horizon());
}

}  // namespace difftop
