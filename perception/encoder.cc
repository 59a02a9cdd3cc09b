#include "perception/encoder.h"

#include <stdexcept>

#include "core/nn/layers.h"

namespace difftop {
namespace {

std::string Dims(nn::Index rows, nn::Index cols) {
  return std::to_string(rows) + " x " + std::to_string(cols);
}

}  // namespace

template <class T>
void Encoder<T>::CheckBatch(const ObsBatchT<T>& obs) const {
  const nn::Index B = obs.batch_size;
  auto fail = [&](const std::string& what) {
    throw std::invalid_argument(name() + " encoder: " + what + " (the encoder was built for windows of " +
                                std::to_string(n_obs_) + " frames)");
  };
  if (obs.n_obs != n_obs_) fail("the batch has windows of " + std::to_string(obs.n_obs) + " frames");
  if (obs.proprio.rows() != n_obs_ * dims_.proprio_dim || obs.proprio.cols() != B) {
    fail("proprio is " + Dims(obs.proprio.rows(), obs.proprio.cols()) + ", expected " +
         Dims(n_obs_ * dims_.proprio_dim, B));
  }
  if (dims_.state_dim > 0 && (obs.state.rows() != n_obs_ * dims_.state_dim || obs.state.cols() != B)) {
    fail("state is " + Dims(obs.state.rows(), obs.state.cols()) + ", expected " +
         Dims(n_obs_ * dims_.state_dim, B));
  }
  if (obs.rgb.size() < dims_.cameras.size()) {
    fail("the batch has " + std::to_string(obs.rgb.size()) + " cameras, expected " +
         std::to_string(dims_.cameras.size()));
  }
  for (std::size_t c = 0; c < dims_.cameras.size(); ++c) {
    const std::size_t bytes =
        static_cast<std::size_t>(B) * n_obs_ * dims_.cameras[c].height * dims_.cameras[c].width * 3;
    if (obs.rgb[c].size() != bytes) {
      fail("camera '" + dims_.cameras[c].name + "' has " + std::to_string(obs.rgb[c].size()) +
           " bytes, expected " + std::to_string(bytes));
    }
  }
  if (dims_.point_rows > 0 &&
      (obs.points.rows() != dims_.point_rows || obs.points.cols() != B * n_obs_ * dims_.num_points)) {
    fail("points are " + Dims(obs.points.rows(), obs.points.cols()) + ", expected " +
         Dims(dims_.point_rows, B * n_obs_ * dims_.num_points));
  }
}

template <class T>
void Encoder<T>::Encode(const ObsBatchT<T>& obs, const nn::ForwardContext& ctx, Matrix* z,
                        Workspace* ws) const {
  CheckBatch(obs);
  PrepareInput(obs, ctx, &ws->input);
  const Matrix& features = net_.Forward(ws->input, &ws->net, ctx);
  z->resize(latent_dim(), obs.batch_size);
  z->topRows(feature_dim()) = features;
  z->bottomRows(proprio_rows()) = obs.proprio;
  ws->batch_size = obs.batch_size;
}

template <class T>
void Encoder<T>::Backward(const Matrix& dL_dz, Workspace* ws, Vector* grad, ObsBatchT<T>* d_obs) const {
  if (ws->batch_size < 0)
    throw std::logic_error(name() + " encoder: call Encode with this workspace before Backward");
  if (dL_dz.rows() != latent_dim() || dL_dz.cols() != ws->batch_size) {
    throw std::invalid_argument(name() + " encoder: dL_dz must be " + Dims(latent_dim(), ws->batch_size) +
                                ", got " + Dims(dL_dz.rows(), dL_dz.cols()));
  }
  net_.Backward(dL_dz.topRows(feature_dim()), &ws->net, d_obs != nullptr ? &ws->dinput : nullptr, grad);
  if (d_obs == nullptr) return;
  const int B = ws->batch_size;
  d_obs->batch_size = B;
  d_obs->n_obs = n_obs_;
  d_obs->proprio = dL_dz.bottomRows(proprio_rows());
  d_obs->state.setZero(dims_.state_dim > 0 ? n_obs_ * dims_.state_dim : 0, dims_.state_dim > 0 ? B : 0);
  d_obs->rgb.clear();
  d_obs->points.setZero(dims_.point_rows,
                        dims_.point_rows > 0 ? static_cast<nn::Index>(B) * n_obs_ * dims_.num_points : 0);
  InputGradient(ws->dinput, B, d_obs);
}

template <class T>
void Encoder<T>::AddLayerNormAndTanh(nn::Index dim, bool layer_norm, bool tanh, Rng* rng) {
  if (layer_norm) net_.Add(std::make_unique<nn::LayerNorm<T>>(dim), rng);
  if (tanh) net_.Add(std::make_unique<nn::ActivationLayer<T>>(nn::Activation::kTanh, dim), rng);
}

template class Encoder<float>;
template class Encoder<double>;

}  // namespace difftop
