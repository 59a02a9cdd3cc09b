#include "baselines/bc.h"

#include <stdexcept>

#include "core/yaml_io.h"

namespace difftop {

DemoDatasetOptions BcPolicy::DatasetOptions(const BcConfig& config, const std::string& obs_mode,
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

BcPolicy::BcPolicy(const BcConfig& config, PolicyMetadata metadata, BasePolicy base)
    : LearnedPolicy({kKind, ToYaml(config), DatasetOptions(config, metadata.observation_mode), config.n_obs,
                     config.horizon, config.n_action_steps, config.train,
                     config.obs_normalizer},
                    std::move(metadata), std::move(base)),
      config_(config) {
  CheckValid(config_, "BcPolicy");
  Rng rng(config_.train.seed);
  encoder_ = MakeEncoder<float>(config_.encoder, observation_mode(), this->metadata().obs_dims, config_.n_obs, &rng);
  head_ = nn::MakeMlp<float>(encoder_->latent_dim(), config_.horizon * action_dim(), config_.head, &rng);
  AddParameterGroup("encoder", encoder_.get());
  AddParameterGroup("head", &head_);
}

const Eigen::MatrixXf& BcPolicy::Forward(const ObsBatch& obs, const nn::ForwardContext& ctx) {
  obs_ = obs;
  normalizers().Apply(&obs_);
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
  window.Resize(metadata().obs_dims, 1, n_obs());
  for (int f = 0; f < n_obs(); ++f) SetObsFrame(history[f], metadata().obs_dims, 0, f, &window);
  const Eigen::MatrixXf& y = Predict(window);
  return Eigen::Map<const Eigen::MatrixXf>(y.data(), action_dim(), horizon());
}

}  // namespace difftop
