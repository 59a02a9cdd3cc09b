#include "baselines/bc_rnn.h"

#include <cstring>
#include <stdexcept>

#include "core/errors.h"
#include "core/nn/gru.h"
#include "core/yaml_io.h"

namespace difftop {
namespace {

// Copies the single frame of window `from` of `src` into window `to` of *dst (both with n_obs = 1).
void CopyFrame(const ObsBatch& src, int from, const ObsDims& dims, int to, ObsBatch* dst) {
  dst->proprio.col(to) = src.proprio.col(from);
  if (dims.state_dim > 0) dst->state.col(to) = src.state.col(from);
  for (std::size_t c = 0; c < dims.cameras.size(); ++c) {
    const std::size_t bytes = static_cast<std::size_t>(dims.cameras[c].height) * dims.cameras[c].width * 3;
    std::memcpy(dst->rgb[c].data() + to * bytes, src.rgb[c].data() + from * bytes, bytes);
  }
  if (dims.point_rows > 0) {
    dst->points.middleCols(static_cast<Eigen::Index>(to) * dims.num_points, dims.num_points) =
        src.points.middleCols(static_cast<Eigen::Index>(from) * dims.num_points, dims.num_points);
  }
}

// One step of nn::Gru's equations (core/nn/gru.h) with the layer's parameter slice `theta`:
// *h <- GRU(x, *h). gi, gh: 3H scratch.
void GruStep(const float* theta, const nn::GruShape& s, const Eigen::VectorXf& x, Eigen::VectorXf* h,
             Eigen::VectorXf* gi, Eigen::VectorXf* gh) {
  const Eigen::Index H = s.hidden_dim, in = s.input_dim;
  const Eigen::Map<const Eigen::MatrixXf> W_ih(theta, 3 * H, in), W_hh(theta + 3 * H * in, 3 * H, H);
  const Eigen::Map<const Eigen::VectorXf> b_ih(theta + 3 * H * (in + H), 3 * H),
      b_hh(theta + 3 * H * (in + H + 1), 3 * H);
  gi->noalias() = W_ih * x;
  *gi += b_ih;
  gh->noalias() = W_hh * *h;
  *gh += b_hh;
  const Eigen::ArrayXf r = (1.0f + (-(gi->head(H) + gh->head(H))).array().exp()).inverse();
  const Eigen::ArrayXf z = (1.0f + (-(gi->segment(H, H) + gh->segment(H, H))).array().exp()).inverse();
  const Eigen::ArrayXf n = (gi->tail(H).array() + r * gh->tail(H).array()).tanh();
  h->array() = (1.0f - z) * n + z * h->array();
}

}  // namespace

DemoDatasetOptions BcRnnPolicy::DatasetOptions(const BcRnnConfig& config, const std::string& obs_mode,
                                               const ChunkedPolicy* /*base*/) {
  DemoDatasetOptions o;
  o.obs_mode = obs_mode;
  o.cameras = config.encoder.cameras;
  o.n_obs = 1;
  o.horizon = config.seq_len;
  o.val_fraction = config.train.val_fraction;
  o.split_seed = config.train.seed;
  return o;
}

void FillSequenceFrames(const DemoBatch& batch, const ObsDims& dims, int seq_len, ObsBatch* frames) {
  const int B = batch.size(), L = seq_len;
  if (batch.obs.n_obs != 1 || batch.obs.batch_size != B || batch.next_obs.batch_size != B * L ||
      batch.next_obs.n_obs != 1) {
    throw std::invalid_argument("FillSequenceFrames: expected a batch of " + std::to_string(B) +
                                " one-frame windows with " + std::to_string(B * L) +
                                " next-observation windows (a dataset with n_obs 1 and horizon seq_len " +
                                std::to_string(L) + ", filled with next observations); got windows of " +
                                std::to_string(batch.obs.n_obs) + " frames and " +
                                std::to_string(batch.next_obs.batch_size) + " next-observation windows");
  }
  frames->Resize(dims, B * L, 1);
  for (int b = 0; b < B; ++b) {
    CopyFrame(batch.obs, b, dims, b * L, frames);
    for (int i = 1; i < L; ++i) CopyFrame(batch.next_obs, b * L + i - 1, dims, b * L + i, frames);
  }
}

// One action per step: the recurrent state carries the history (n_obs 1, horizon 1).
BcRnnPolicy::BcRnnPolicy(const BcRnnConfig& config, PolicyMetadata metadata, BasePolicy base)
    : LearnedPolicy({kKind, ToYaml(config), DatasetOptions(config, metadata.observation_mode), 1, 1, 1, config.train,
                     config.obs_normalizer},
                    std::move(metadata), std::move(base)),
      config_(config) {
  CheckValid(config_, "BcRnnPolicy");
  const int na = action_dim();
  Rng rng(config_.train.seed);
  encoder_ = MakeEncoder<float>(config_.encoder, observation_mode(), this->metadata().obs_dims, 1, &rng);
  nn::Index in = encoder_->latent_dim();
  for (int i = 0; i < config_.rnn.num_layers; ++i) {
    nn::GruShape s;
    s.input_dim = in;
    s.hidden_dim = config_.rnn.hidden_dim;
    s.seq_len = config_.seq_len;
    s.return_sequence = true;
    rnn_.Add(std::make_unique<nn::Gru<float>>(s), &rng);
    in = s.hidden_dim;
  }
  const int out = config_.gmm.enabled ? GmmParamRows(config_.gmm.modes, na) : na;
  head_ = nn::MakeMlp<float>(static_cast<int>(in), out, config_.head, &rng);
  hidden_.resize(config_.rnn.num_layers);
  AddParameterGroup("encoder", encoder_.get());
  AddParameterGroup("rnn", &rnn_);
  AddParameterGroup("head", &head_);
}

const Eigen::MatrixXf& BcRnnPolicy::Forward(const ObsBatch& frames, const nn::ForwardContext& ctx) {
  if (frames.n_obs != 1 || frames.batch_size % config_.seq_len != 0 || frames.batch_size == 0) {
    throw std::invalid_argument("BcRnnPolicy: expected a positive multiple of seq_len (" +
                                std::to_string(config_.seq_len) + ") one-frame windows, got " +
                                std::to_string(frames.batch_size) + " windows of " +
                                std::to_string(frames.n_obs) + " frames");
  }
  frames_ = frames;
  normalizers().Apply(&frames_);
  encoder_->Encode(frames_, ctx, &z_, &enc_ws_);
  const Eigen::MatrixXf& h = rnn_.Forward(z_, &rnn_ws_, ctx);
  return head_.Forward(h, &head_ws_, ctx);
}

const Eigen::MatrixXf& BcRnnPolicy::PredictSequences(const ObsBatch& frames) { return Forward(frames, {}); }

double BcRnnPolicy::Loss(const DemoBatch& batch, const nn::ForwardContext& ctx, nn::Vector<float>* grad) {
  const int L = config_.seq_len, na = action_dim(), B = batch.size();
  if (batch.actions.rows() != static_cast<Eigen::Index>(L) * na || batch.actions.cols() != B) {
    throw std::invalid_argument("BcRnnPolicy::Loss: the batch's action chunks are " +
                                std::to_string(batch.actions.rows()) + " x " +
                                std::to_string(batch.actions.cols()) +
                                ", expected seq_len * action_dim = " + std::to_string(L * na) + " rows");
  }
  FillSequenceFrames(batch, metadata().obs_dims, L, &seq_frames_);
  const Eigen::MatrixXf& y = Forward(seq_frames_, ctx);
  // Column b L + i of the targets is a_{t+i} of sample b: the chunk's rows i na .. i na + na - 1.
  const Eigen::Map<const Eigen::MatrixXf> targets(batch.actions.data(), na, static_cast<Eigen::Index>(B) * L);
  double loss = 0.0;
  if (config_.gmm.enabled) {
    const double n = static_cast<double>(targets.cols());
    targets_ = targets;
    loss = GmmNegLogLikelihood<float>(y, targets_, config_.gmm.modes, config_.gmm.min_std,
                                      grad != nullptr ? &dy_ : nullptr) /
           n;
    if (grad != nullptr) dy_ *= static_cast<float>(1.0 / n);
  } else {
    dy_ = y - targets;
    const double n = static_cast<double>(dy_.size());
    loss = static_cast<double>(dy_.squaredNorm()) / n;
    dy_ *= static_cast<float>(2.0 / n);
  }
  if (grad == nullptr) return loss;
  const nn::Index ne = encoder_->num_parameters(), nr = rnn_.num_parameters(), nh = head_.num_parameters();
  if (grad->size() != ne + nr + nh) throw std::invalid_argument("BcRnnPolicy::Loss: grad has the wrong size");
  grad_head_.setZero(nh);
  grad_rnn_.setZero(nr);
  grad_encoder_.setZero(ne);
  head_.Backward(dy_, &head_ws_, &dh_, &grad_head_);
  rnn_.Backward(dh_, &rnn_ws_, &dz_, &grad_rnn_);
  encoder_->Backward(dz_, &enc_ws_, &grad_encoder_);
  grad->head(ne) += grad_encoder_;
  grad->segment(ne, nr) += grad_rnn_;
  grad->tail(nh) += grad_head_;
  return loss;
}

void BcRnnPolicy::OnEpisodeStart(uint64_t seed) {
  step_ = 0;
  rng_ = Rng(seed);
}

Eigen::MatrixXf BcRnnPolicy::PredictChunk(const std::deque<Observation>& history) {
  if (step_ % config_.seq_len == 0) {
    for (Eigen::VectorXf& h : hidden_) h.setZero(config_.rnn.hidden_dim);
  }
  ++step_;
  step_frame_.Resize(metadata().obs_dims, 1, 1);
  SetObsFrame(history.back(), metadata().obs_dims, 0, 0, &step_frame_);
  normalizers().Apply(&step_frame_);
  encoder_->Encode(step_frame_, {}, &z_, &enc_ws_);
  x_ = z_.col(0);
  for (int i = 0; i < config_.rnn.num_layers; ++i) {
    const auto& gru = static_cast<const nn::Gru<float>&>(rnn_.layer(i));
    GruStep(rnn_.parameters().data() + rnn_.parameter_offset(i), gru.shape(), x_, &hidden_[i], &gi_, &gh_);
    x_ = hidden_[i];
  }
  const Eigen::MatrixXf& y = head_.Forward(x_, &head_ws_);
  if (!config_.gmm.enabled) return y;
  return GmmAct<float>(y.col(0), action_dim(), config_.gmm, &rng_);
}

}  // namespace difftop
