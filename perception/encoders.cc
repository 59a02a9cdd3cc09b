#include "perception/encoders.h"

#include <algorithm>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "core/errors.h"
#include "core/nn/conv2d.h"
#include "core/nn/layers.h"
#include "core/nn/max_pool_groups.h"

namespace difftop {
namespace {

using nn::Index;

std::string Dims(Index rows, Index cols) { return std::to_string(rows) + " x " + std::to_string(cols); }

SourceLocation Where(const EncoderConfig& config) {
  return config.where.file.empty() ? SourceLocation{"encoder", 0, 0} : config.where;
}

/// Concatenates the features of each group of `group` consecutive columns: input R x (B g), column b g + f;
/// output (g R) x B, rows f R .. f R + R - 1 of column b = input column b g + f. In column-major storage
/// the two are the same memory, so every pass is a reshape (the layer is linear, without parameters).
template <class T>
class ConcatGroupedColumns final : public nn::Layer<T> {
 public:
  ConcatGroupedColumns(Index rows, Index group) : rows_(rows), group_(group) {}
  std::unique_ptr<nn::Layer<T>> Clone() const override {
    return std::make_unique<ConcatGroupedColumns>(*this);
  }
  std::string type_name() const override { return "ConcatGroupedColumns"; }
  Index in_rows() const override { return rows_; }
  Index out_rows() const override { return rows_ * group_; }
  Index OutputCols(Index in_cols) const override {
    if (in_cols <= 0 || in_cols % group_ != 0) {
      throw std::invalid_argument("ConcatGroupedColumns: " + std::to_string(in_cols) +
                                  " columns are not a positive multiple of the group size " +
                                  std::to_string(group_));
    }
    return in_cols / group_;
  }
  bool supports_tangent_backward() const override { return true; }

  void Forward(const T*, const nn::Matrix<T>& X, nn::Matrix<T>* Y, nn::LayerCache*,
               const nn::ForwardContext&) const override {
    *Y = Eigen::Map<const nn::Matrix<T>>(X.data(), out_rows(), X.cols() / group_);
  }
  void Backward(const T*, const nn::Matrix<T>& X, const nn::Matrix<T>&, const nn::Matrix<T>& dY,
                nn::LayerCache*, nn::Matrix<T>* dX, T*) const override {
    if (dX != nullptr) *dX = Eigen::Map<const nn::Matrix<T>>(dY.data(), rows_, X.cols());
  }
  // Xdot column c K + k is tangent k of input column c = b g + f; Ydot column b K + k, rows f R.
  void Tangent(const T*, const nn::Matrix<T>& X, const nn::Matrix<T>&, const nn::Matrix<T>& Xdot,
               nn::LayerCache*, nn::Matrix<T>* Ydot) const override {
    const Index K = Xdot.cols() / X.cols(), B = X.cols() / group_;
    Ydot->resize(out_rows(), B * K);
    for (Index b = 0; b < B; ++b) {
      for (Index f = 0; f < group_; ++f) {
        for (Index k = 0; k < K; ++k)
          Ydot->block(f * rows_, b * K + k, rows_, 1) = Xdot.col((b * group_ + f) * K + k);
      }
    }
  }
  void TangentBackward(const T*, const nn::Matrix<T>& X, const nn::Matrix<T>&, const nn::Matrix<T>&,
                       const nn::Matrix<T>&, const nn::Matrix<T>& Ybar, const nn::Matrix<T>& Ydotbar,
                       nn::LayerCache*, nn::Matrix<T>* Xbar, nn::Matrix<T>* Xdotbar, T*) const override {
    // K = 1: both passes are the reshape.
    if (Xbar != nullptr) *Xbar = Eigen::Map<const nn::Matrix<T>>(Ybar.data(), rows_, X.cols());
    if (Xdotbar != nullptr) *Xdotbar = Eigen::Map<const nn::Matrix<T>>(Ydotbar.data(), rows_, X.cols());
  }

 private:
  Index rows_, group_;
};

// Appends the optional LayerNorm and tanh after the final Linear (DrQ's trunk).
template <class T>
void AddTrunk(nn::Sequential<T>* net, Index dim, bool layer_norm, bool tanh, Rng* rng) {
  if (layer_norm) net->Add(std::make_unique<nn::LayerNorm<T>>(dim), rng);
  if (tanh) net->Add(std::make_unique<nn::ActivationLayer<T>>(nn::Activation::kTanh, dim), rng);
}

}  // namespace

std::string ResolveEncoderKind(const EncoderConfig& config, const std::string& obs_mode) {
  const std::string by_mode = obs_mode == "state"        ? "state"
                              : obs_mode == "rgb"        ? "image"
                              : obs_mode == "pointcloud" ? "pointnet"
                                                         : "";
  if (by_mode.empty()) {
    throw ConfigError(Where(config),
                      "unknown observation mode '" + obs_mode + "' (valid: state, rgb, pointcloud)");
  }
  if (config.kind == "auto") return by_mode;
  if (config.kind != by_mode) {
    throw ConfigError(Where(config), "encoder.kind '" + config.kind + "' does not fit observation mode '" +
                                         obs_mode + "' (it needs '" + by_mode + "', or 'auto')");
  }
  return config.kind;
}

// ---------------------------------------------------------------------------------------------------
// Encoder

template <class T>
void Encoder<T>::CheckBatch(const ObsBatchT<T>& obs) const {
  const Index B = obs.batch_size;
  auto fail = [&](const std::string& what) {
    throw std::invalid_argument(kind() + " encoder: " + what + " (the encoder was built for windows of " +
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
    throw std::logic_error(kind() + " encoder: call Encode with this workspace before Backward");
  if (dL_dz.rows() != latent_dim() || dL_dz.cols() != ws->batch_size) {
    throw std::invalid_argument(kind() + " encoder: dL_dz must be " + Dims(latent_dim(), ws->batch_size) +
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
                        dims_.point_rows > 0 ? static_cast<Index>(B) * n_obs_ * dims_.num_points : 0);
  InputGradient(ws->dinput, B, d_obs);
}

// ---------------------------------------------------------------------------------------------------
// StateEncoder

template <class T>
StateEncoder<T>::StateEncoder(const EncoderConfig& config, const ObsDims& dims, int n_obs, Rng* rng)
    : Encoder<T>(dims, n_obs) {
  if (dims.state_dim <= 0)
    throw ConfigError(Where(config), "the state encoder needs privileged state (state_dim > 0)");
  nn::MlpConfig mlp;
  mlp.hidden_dims = config.state.hidden_dims;
  mlp.activation = config.state.activation;
  mlp.layer_norm = config.state.layer_norm;
  this->net_ = nn::MakeMlp<T>(n_obs * (dims.proprio_dim + dims.state_dim), config.latent_dim, mlp, rng);
}

template <class T>
void StateEncoder<T>::PrepareInput(const ObsBatchT<T>& obs, const nn::ForwardContext&, Matrix* input) const {
  const Index p = obs.proprio.rows(), s = obs.state.rows();
  input->resize(p + s, obs.batch_size);
  input->topRows(p) = obs.proprio;
  input->bottomRows(s) = obs.state;
}

template <class T>
void StateEncoder<T>::InputGradient(const Matrix& dinput, int, ObsBatchT<T>* d_obs) const {
  const Index p = d_obs->proprio.rows();
  d_obs->proprio += dinput.topRows(p);
  d_obs->state = dinput.bottomRows(dinput.rows() - p);
}

// ---------------------------------------------------------------------------------------------------
// ImageEncoder

template <class T>
ImageEncoder<T>::ImageEncoder(const EncoderConfig& config, const ObsDims& dims, int n_obs, Rng* rng)
    : Encoder<T>(dims, n_obs), config_(config.image) {
  if (dims.cameras.empty()) throw ConfigError(Where(config), "the image encoder needs at least one camera");
  const ImageEncoderConfig& c = config_;
  if (c.kernels.empty() || c.kernels.size() != c.strides.size()) {
    throw ConfigError(Where(config), "image: kernels and strides need the same, non-zero number of entries");
  }
  Index channels = 3 * n_obs * static_cast<Index>(dims.cameras.size()), size = c.image_size;
  for (std::size_t i = 0; i < c.kernels.size(); ++i) {
    nn::Conv2dShape s;
    s.in_channels = channels;
    s.in_height = s.in_width = size;
    s.out_channels = c.channels;
    s.kernel = c.kernels[i];
    s.stride = c.strides[i];
    if (size < s.kernel) {
      throw ConfigError(Where(config), "image: conv layer " + std::to_string(i) + " (kernel " +
                                           std::to_string(s.kernel) + ") does not fit its " +
                                           std::to_string(size) + " x " + std::to_string(size) +
                                           " input; use a larger image_size or "
                                           "fewer / smaller layers");
    }
    this->net_.Add(std::make_unique<nn::Conv2d<T>>(s), rng);
    channels = c.channels;
    size = s.out_height();
    this->net_.Add(std::make_unique<nn::ActivationLayer<T>>(nn::Activation::kReLU, channels * size * size),
                   rng);
  }
  this->net_.Add(std::make_unique<nn::Linear<T>>(channels * size * size, config.latent_dim,
                                                 nn::InitSpec{nn::InitScheme::kKaimingUniform, 1.0}),
                 rng);
  AddTrunk(&this->net_, config.latent_dim, c.layer_norm, c.tanh, rng);
}

template <class T>
void ImageEncoder<T>::PrepareInput(const ObsBatchT<T>& obs, const nn::ForwardContext& ctx,
                                   Matrix* input) const {
  const int S = config_.image_size, n = this->n_obs_, pad = config_.random_shift_pad;
  const bool shift = ctx.training && pad > 0;
  if (shift && ctx.rng == nullptr) {
    throw std::logic_error("image encoder: random-shift augmentation in training needs ForwardContext::rng");
  }
  const std::vector<CameraDims>& cams = this->dims_.cameras;
  const Index plane = static_cast<Index>(S) * S;
  input->resize(3 * n * static_cast<Index>(cams.size()) * plane, obs.batch_size);
  cv::Mat resized;
  const T inv255 = T(1) / T(255), half = T(0.5);
  for (int b = 0; b < obs.batch_size; ++b) {
    int dx = pad, dy = pad;  // the centred crop is the identity
    if (shift) {
      dx = static_cast<int>(ctx.rng->UniformInt(2 * pad + 1));
      dy = static_cast<int>(ctx.rng->UniformInt(2 * pad + 1));
    }
    T* col = input->col(b).data();
    for (std::size_t c = 0; c < cams.size(); ++c) {
      const int h = cams[c].height, w = cams[c].width;
      for (int f = 0; f < n; ++f) {
        const uint8_t* src = obs.rgb[c].data() + (static_cast<std::size_t>(b) * n + f) * h * w * 3;
        if (h != S || w != S) {
          const cv::Mat in(h, w, CV_8UC3, const_cast<uint8_t*>(src));
          cv::resize(in, resized, cv::Size(S, S), 0, 0, cv::INTER_AREA);
          src = resized.ptr<uint8_t>();
        }
        T* dst = col + (static_cast<Index>(c) * n + f) * 3 * plane;
        for (int y = 0; y < S; ++y) {
          const int sy = std::clamp(y + dy - pad, 0, S - 1);
          for (int x = 0; x < S; ++x) {
            const int sx = std::clamp(x + dx - pad, 0, S - 1);
            const uint8_t* px = src + (static_cast<std::size_t>(sy) * S + sx) * 3;
            for (int k = 0; k < 3; ++k) dst[k * plane + y * S + x] = T(px[k]) * inv255 - half;
          }
        }
      }
    }
  }
}

template <class T>
void ImageEncoder<T>::InputGradient(const Matrix&, int, ObsBatchT<T>*) const {}

// ---------------------------------------------------------------------------------------------------
// PointNetEncoder

template <class T>
PointNetEncoder<T>::PointNetEncoder(const EncoderConfig& config, const ObsDims& dims, int n_obs, Rng* rng)
    : Encoder<T>(dims, n_obs), in_rows_(config.pointnet.color ? 6 : 3) {
  if (dims.point_rows <= 0 || dims.num_points <= 0) {
    throw ConfigError(Where(config), "the PointNet encoder needs points (point_rows and num_points > 0)");
  }
  if (config.pointnet.color && dims.point_rows < 6) {
    throw ConfigError(Where(config), "pointnet.color needs points with colour (6 rows), but the data has " +
                                         std::to_string(dims.point_rows) +
                                         " rows: record with pointcloud.color: true in the task, or set "
                                         "pointnet.color: false");
  }
  Index prev = in_rows_;
  for (int width : config.pointnet.point_dims) {
    this->net_.Add(std::make_unique<nn::Linear<T>>(prev, width), rng);
    this->net_.Add(std::make_unique<nn::LayerNorm<T>>(width), rng);
    this->net_.Add(std::make_unique<nn::ActivationLayer<T>>(nn::Activation::kReLU, width), rng);
    prev = width;
  }
  this->net_.Add(std::make_unique<nn::MaxPoolGroups<T>>(prev, dims.num_points), rng);
  this->net_.Add(std::make_unique<ConcatGroupedColumns<T>>(prev, n_obs), rng);
  this->net_.Add(std::make_unique<nn::Linear<T>>(prev * n_obs, config.latent_dim,
                                                 nn::InitSpec{nn::InitScheme::kKaimingUniform, 1.0}),
                 rng);
  AddTrunk(&this->net_, config.latent_dim, config.pointnet.layer_norm, config.pointnet.tanh, rng);
}

template <class T>
void PointNetEncoder<T>::PrepareInput(const ObsBatchT<T>& obs, const nn::ForwardContext&,
                                      Matrix* input) const {
  *input = obs.points.topRows(in_rows_);
}

template <class T>
void PointNetEncoder<T>::InputGradient(const Matrix& dinput, int, ObsBatchT<T>* d_obs) const {
  d_obs->points.topRows(in_rows_) = dinput;
}

// ---------------------------------------------------------------------------------------------------

template <class T>
std::unique_ptr<Encoder<T>> MakeEncoder(const EncoderConfig& config, const std::string& obs_mode,
                                        const ObsDims& dims, int n_obs, Rng* rng) {
  if (n_obs < 1) throw std::invalid_argument("MakeEncoder: n_obs must be >= 1");
  const std::string kind = ResolveEncoderKind(config, obs_mode);
  for (const std::string& name : config.cameras) {
    if (std::none_of(dims.cameras.begin(), dims.cameras.end(),
                     [&](const CameraDims& c) { return c.name == name; })) {
      std::string have;
      for (const CameraDims& c : dims.cameras) have += (have.empty() ? "" : ", ") + c.name;
      throw ConfigError(Where(config), "encoder.cameras names '" + name +
                                           "', which the data does not have (cameras: " +
                                           (have.empty() ? "none" : have) + ")");
    }
  }
  if (kind == "state") return std::make_unique<StateEncoder<T>>(config, dims, n_obs, rng);
  if (kind == "image") return std::make_unique<ImageEncoder<T>>(config, dims, n_obs, rng);
  return std::make_unique<PointNetEncoder<T>>(config, dims, n_obs, rng);
}

template class Encoder<float>;
template class Encoder<double>;
template class StateEncoder<float>;
template class StateEncoder<double>;
template class ImageEncoder<float>;
template class ImageEncoder<double>;
template class PointNetEncoder<float>;
template class PointNetEncoder<double>;
template std::unique_ptr<Encoder<float>> MakeEncoder<float>(const EncoderConfig&, const std::string&,
                                                            const ObsDims&, int, Rng*);
template std::unique_ptr<Encoder<double>> MakeEncoder<double>(const EncoderConfig&, const std::string&,
                                                              const ObsDims&, int, Rng*);

}  // namespace difftop
