#include "baselines/residual.h"

#include <algorithm>
#include <stdexcept>

#include "core/errors.h"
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

DemoDatasetOptions ResidualPolicy::DatasetOptions(const ResidualConfig& config, const std::string& obs_mode,
                                                  const ChunkedPolicy* base) {
  if (base == nullptr) throw std::invalid_argument("ResidualPolicy: needs a base policy");
  DemoDatasetOptions o;
  o.obs_mode = obs_mode;
  o.cameras = config.encoder.cameras;
  o.n_obs = base->n_obs();
  o.horizon = base->horizon();
  o.val_fraction = config.train.val_fraction;
  o.split_seed = config.train.seed;
  return o;
}

namespace {

// The residual takes the base's chunk shape (see the file comment).
LearnedPolicy::Setup ResidualSetup(const ResidualConfig& config, const PolicyMetadata& metadata,
                                   const BasePolicy& base) {
  const DemoDatasetOptions data = ResidualPolicy::DatasetOptions(config, metadata.observation_mode, base.policy.get());
  return {ResidualPolicy::kKind,  ToYaml(config),
          data,                   data.n_obs,
          data.horizon,           base.policy->n_action_steps(),
          config.train,           config.obs_normalizer};
}

}  // namespace

ResidualPolicy::ResidualPolicy(const ResidualConfig& config, PolicyMetadata metadata, BasePolicy base)
    : LearnedPolicy(ResidualSetup(config, metadata, base), std::move(metadata), std::move(base)), config_(config) {
  CheckValid(config_, "ResidualPolicy");
  Rng rng(config_.train.seed);
  encoder_ = MakeEncoder<float>(config_.encoder, observation_mode(), this->metadata().obs_dims, n_obs(), &rng);
  const int chunk_rows = horizon() * action_dim();
  head_ = nn::MakeMlp<float>(encoder_->latent_dim() + chunk_rows, chunk_rows, config_.head, &rng);
  head_.InitializeLayer(LastLinearLayer(head_), {nn::InitScheme::kZero, 0.0}, &rng);
  AddParameterGroup("encoder", encoder_.get());
  AddParameterGroup("head", &head_);
}

void ResidualPolicy::PrepareTraining(const DemoDataset& data) { CacheBaseChunks(data); }

void ResidualPolicy::CacheBaseChunks(const DemoDataset& data) {
  if (data.n_obs() != n_obs() || data.horizon() != horizon() || !(data.dims() == metadata().obs_dims)) {
    throw std::invalid_argument("ResidualPolicy::CacheBaseChunks: the dataset (n_obs " +
                                std::to_string(data.n_obs()) + ", horizon " + std::to_string(data.horizon()) +
                                ") does not fit the base (n_obs " + std::to_string(n_obs()) + ", horizon " +
                                std::to_string(horizon()) + "): use ResidualPolicy::DatasetOptions");
  }
  base_cache_.Fill(mutable_base(), data);
}

Eigen::Map<const Eigen::VectorXf> ResidualPolicy::cached_base_chunk(const SampleIndex& s) const {
  return base_cache_.chunk(s);
}

const Eigen::MatrixXf& ResidualPolicy::Forward(const ObsBatch& obs, const Eigen::MatrixXf& base_chunks,
                                               const nn::ForwardContext& ctx) {
  obs_ = obs;
  normalizers().Apply(&obs_);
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

Eigen::MatrixXf ResidualPolicy::PredictChunk(const std::deque<Observation>& history) {
  const Eigen::MatrixXf base = mutable_base()->PredictChunkFrom(history).cwiseMax(-1.0f).cwiseMin(1.0f);
  chunk_obs_.Resize(metadata().obs_dims, 1, n_obs());
  for (int f = 0; f < n_obs(); ++f) SetObsFrame(history[f], metadata().obs_dims, 0, f, &chunk_obs_);
  base_batch_ = Eigen::Map<const Eigen::VectorXf>(base.data(), base.size());
  const Eigen::MatrixXf& delta = Forward(chunk_obs_, base_batch_, {});
  Eigen::MatrixXf chunk = base;
  Eigen::Map<Eigen::VectorXf>(chunk.data(), chunk.size()) += static_cast<float>(config_.scale) * delta.col(0);
  return chunk;
}

}  // namespace difftop
